// Bundles the viewer page for `mocap view`: src/main.js with three.js from node_modules
// into OUT/viewer.js (one file, no run-time fetches), plus index.html and style.css.
// Usage: node build.mjs OUT_DIR   (run by the CMake build; `npm ci` first)
import { build } from 'esbuild';
import { copyFileSync, mkdirSync } from 'node:fs';
import path from 'node:path';
import { fileURLToPath } from 'node:url';

const here = path.dirname(fileURLToPath(import.meta.url));
const out = path.resolve(process.argv[2] ?? path.join(here, 'dist'));
mkdirSync(out, { recursive: true });

await build({
  entryPoints: [path.join(here, 'src', 'main.js')],
  bundle: true,
  format: 'iife',
  target: ['es2020'],
  minify: true,
  sourcemap: false,
  legalComments: 'linked',  // three.js's licence text goes beside the bundle
  outfile: path.join(out, 'viewer.js'),
  logLevel: 'warning',
});
for (const f of ['index.html', 'style.css']) copyFileSync(path.join(here, 'src', f), path.join(out, f));
console.log(`viewer: page built in ${out}`);
