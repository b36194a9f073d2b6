// Parses a BVH file with three.js's BVHLoader repeatedly and prints MB/s, to compare
// with bench_formats (BM_ParseBvh). Wall-clock and CPU time are both reported, as the
// machine may be shared. Usage: node bench_bvhloader.mjs [FILE.bvh] [seconds]
import { readFileSync } from 'node:fs';
import { fileURLToPath } from 'node:url';
import path from 'node:path';
import { BVHLoader } from 'three/examples/jsm/loaders/BVHLoader.js';

const here = path.dirname(fileURLToPath(import.meta.url));
const file = process.argv[2] ?? path.join(here, '..', '..', '..', 'shared', 'data', 'cmu', '01_01.bvh');
const seconds = Number(process.argv[3] ?? 5);
const text = readFileSync(file, 'utf8');
const loader = new BVHLoader();

let result = loader.parse(text);  // warm-up
for (let i = 0; i < 2; ++i) result = loader.parse(text);
const c0 = process.cpuUsage();
const t0 = process.hrtime.bigint();
let n = 0;
let elapsed = 0;
while (elapsed < seconds) {
  result = loader.parse(text);
  ++n;
  elapsed = Number(process.hrtime.bigint() - t0) / 1e9;
}
const cpu = process.cpuUsage(c0);
const cpuSeconds = (cpu.user + cpu.system) / 1e6;
const mb = text.length / 1e6;
console.log(JSON.stringify({
  file, bytes: text.length, iterations: n,
  ms_per_parse: (elapsed / n) * 1e3,
  mb_per_s: (mb * n) / elapsed,
  cpu_ms_per_parse: (cpuSeconds / n) * 1e3,
  mb_per_cpu_s: (mb * n) / cpuSeconds,
  bones: result.skeleton.bones.length,
  tracks: result.clip.tracks.length,
  node: process.version,
}));
