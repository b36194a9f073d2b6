// The 3D view: floor, rig cameras as frusta with names, markers (instanced spheres with
// trails) and skeletons, drawn with three.js. Data arrive in the suite's world frame
// (Z up, metres); three.js is Y up, so (x, y, z) is drawn at (x, z, -y).
import * as THREE from 'three';
import { OrbitControls } from 'three/addons/controls/OrbitControls.js';
import { CSS2DRenderer, CSS2DObject } from 'three/addons/renderers/CSS2DRenderer.js';
import { labelColor, residualColor, STATE_COLORS, isUnlabelled } from './colors.js';

const MARKER_RADIUS = 0.012;  // metres: a 14 mm marker drawn a little larger to be seen
const JOINT_RADIUS = 0.018;

export function toThree(x, y, z, out = new THREE.Vector3()) {
  return out.set(x, z, -y);
}

function label2d(text, cls) {
  const el = document.createElement('div');
  el.className = `label2d ${cls}`;
  el.textContent = text;
  return new CSS2DObject(el);
}

// Residual at which the ramp reaches red, per unit.
function residualScale(unit) {
  if (unit === 'px') return 2.0;
  if (unit === 'mm') return 4.0;
  if (unit === 'm') return 0.004;
  return 1.0;
}

class MarkerLayer {
  constructor(item, data, parent) {
    this.item = item;
    this.data = data;
    this.nM = data.labels.length;
    this.nF = data.num_frames;
    this.group = new THREE.Group();
    parent.add(this.group);
    const geo = new THREE.SphereGeometry(MARKER_RADIUS, 14, 10);
    const mat = new THREE.MeshStandardMaterial({ roughness: 0.45, metalness: 0.0 });
    this.mesh = new THREE.InstancedMesh(geo, mat, Math.max(1, this.nM));
    this.mesh.frustumCulled = false;
    this.group.add(this.mesh);
    this.trailMax = 600;
    const segs = Math.max(1, this.nM) * this.trailMax;
    this.trailPos = new Float32Array(segs * 6);
    this.trailCol = new Float32Array(segs * 6);
    const tg = new THREE.BufferGeometry();
    tg.setAttribute('position', new THREE.BufferAttribute(this.trailPos, 3).setUsage(THREE.DynamicDrawUsage));
    tg.setAttribute('color', new THREE.BufferAttribute(this.trailCol, 3).setUsage(THREE.DynamicDrawUsage));
    tg.setDrawRange(0, 0);
    this.trails = new THREE.LineSegments(tg, new THREE.LineBasicMaterial({ vertexColors: true, transparent: true, opacity: 0.8 }));
    this.trails.frustumCulled = false;
    this.group.add(this.trails);
    this.labels = null;
    this.visible = [];  // world positions (three frame) of the markers drawn this frame
    this.labelColors = data.labels.map(labelColor);
  }

  point(f, k, out) {
    const i = (f * this.nM + k) * 3;
    const p = this.data.points;
    if (p[i] === null || p[i] === undefined) return null;
    return toThree(p[i], p[i + 1], p[i + 2], out);
  }

  residual(f, k) {
    const r = this.data.residual;
    return r ? r[f * this.nM + k] : undefined;
  }

  // What a sample is: "measured", "filled" (residual 0 in the file, or no detection
  // near its reprojection) or "unlabelled"; "unknown" when the file says nothing.
  state(f, k) {
    if (isUnlabelled(this.data.labels[k])) return 'unlabelled';
    const r = this.residual(f, k);
    if (r === undefined) return 'unknown';
    if (r === 0 || r < 0) return 'filled';
    return 'measured';
  }

  color(f, k, mode) {
    if (mode === 'residual') {
      const r = this.residual(f, k);
      if (r === undefined || r <= 0) return STATE_COLORS.unknown;
      return residualColor(r, residualScale(this.data.residual_unit));
    }
    if (mode === 'state') return STATE_COLORS[this.state(f, k)];
    return this.labelColors[k];
  }

  showLabels(on) {
    if (on && !this.labels) {
      this.labels = this.data.labels.map((l) => {
        const o = label2d(l, 'marker');
        this.group.add(o);
        return o;
      });
    }
    if (this.labels) for (const o of this.labels) o.visible = on;
    this.labelsOn = on;
  }

  update(f, mode, trailLen, show) {
    const m = new THREE.Matrix4();
    const c = new THREE.Color();
    const p = new THREE.Vector3();
    const stats = { seen: 0, total: this.nM, resSum: 0, resN: 0, resMax: 0, filled: 0, unit: this.data.residual_unit };
    this.visible = [];
    const inRange = f >= 0 && f < this.nF;
    for (let k = 0; k < this.nM; ++k) {
      const ok = inRange && show && this.point(f, k, p);
      if (ok) {
        m.makeTranslation(p.x, p.y, p.z);
        this.visible.push({ k, pos: p.clone() });
        stats.seen++;
        const r = this.residual(f, k);
        if (r > 0) {
          stats.resSum += r;
          stats.resN++;
          stats.resMax = Math.max(stats.resMax, r);
        } else if (r !== undefined) stats.filled++;
      } else {
        m.makeScale(0, 0, 0);
      }
      this.mesh.setMatrixAt(k, m);
      const [r, g, b] = this.color(inRange ? f : 0, k, mode);
      this.mesh.setColorAt(k, c.setRGB(r, g, b, THREE.SRGBColorSpace));
      if (this.labels) {
        this.labels[k].visible = Boolean(ok) && this.labelsOn;
        if (ok) this.labels[k].position.set(p.x, p.y + 0.03, p.z);
      }
    }
    this.mesh.instanceMatrix.needsUpdate = true;
    if (this.mesh.instanceColor) this.mesh.instanceColor.needsUpdate = true;
    this.updateTrails(f, Math.min(trailLen, this.trailMax), show && inRange);
    return stats;
  }

  updateTrails(f, len, show) {
    let n = 0;
    const a = new THREE.Vector3(), b = new THREE.Vector3();
    if (show && len > 0) {
      for (let k = 0; k < this.nM; ++k) {
        const [r, g, bl] = this.labelColors[k];
        for (let d = 1; d <= len; ++d) {
          const f1 = f - d + 1, f0 = f - d;
          if (f0 < 0) break;
          // A gap breaks the trail: segments only between two present samples.
          if (!this.point(f1, k, a) || !this.point(f0, k, b)) continue;
          const fade = 1 - (d - 1) / len, fade0 = 1 - d / len;
          const o = n * 6;
          this.trailPos.set([a.x, a.y, a.z, b.x, b.y, b.z], o);
          this.trailCol.set([r * fade, g * fade, bl * fade, r * fade0, g * fade0, bl * fade0], o);
          ++n;
        }
      }
    }
    const g = this.trails.geometry;
    g.setDrawRange(0, n * 2);
    g.attributes.position.needsUpdate = true;
    g.attributes.color.needsUpdate = true;
  }

  dispose() {}
}

class SkeletonLayer {
  constructor(item, data, parent) {
    this.item = item;
    this.data = data;
    this.nJ = data.joints.length;
    this.nF = data.num_frames;
    this.group = new THREE.Group();
    parent.add(this.group);
    this.bones = data.joints.map((j, i) => [j.parent, i]).filter(([p]) => p >= 0);
    this.bonePos = new Float32Array(Math.max(1, this.bones.length) * 6);
    const g = new THREE.BufferGeometry();
    g.setAttribute('position', new THREE.BufferAttribute(this.bonePos, 3).setUsage(THREE.DynamicDrawUsage));
    this.lines = new THREE.LineSegments(g, new THREE.LineBasicMaterial({ color: 0xf5e6c8 }));
    this.lines.frustumCulled = false;
    this.group.add(this.lines);
    this.jointIdx = data.joints.map((j, i) => [j, i]).filter(([j]) => !j.end_site).map(([, i]) => i);
    this.mesh = new THREE.InstancedMesh(
      new THREE.SphereGeometry(JOINT_RADIUS, 12, 8),
      new THREE.MeshStandardMaterial({ color: 0xf5e6c8, roughness: 0.6, transparent: true, opacity: 0.85 }),
      Math.max(1, this.jointIdx.length));
    this.mesh.frustumCulled = false;
    this.group.add(this.mesh);
    this.visible = [];
  }

  joint(f, j, out) {
    const i = (f * this.nJ + j) * 3, p = this.data.positions;
    return toThree(p[i], p[i + 1], p[i + 2], out);
  }

  update(f, show) {
    const inRange = show && f >= 0 && f < this.nF;
    this.group.visible = inRange;
    this.visible = [];
    if (!inRange) return 0;
    const a = new THREE.Vector3(), b = new THREE.Vector3();
    this.bones.forEach(([p, c], n) => {
      this.joint(f, p, a);
      this.joint(f, c, b);
      this.bonePos.set([a.x, a.y, a.z, b.x, b.y, b.z], n * 6);
    });
    this.lines.geometry.attributes.position.needsUpdate = true;
    const m = new THREE.Matrix4();
    this.jointIdx.forEach((j, n) => {
      this.joint(f, j, a);
      m.makeTranslation(a.x, a.y, a.z);
      this.mesh.setMatrixAt(n, m);
      this.visible.push({ k: j, pos: a.clone() });
    });
    this.mesh.instanceMatrix.needsUpdate = true;
    return this.jointIdx.length;
  }
}

// Frusta of a rig's posed cameras, depth `depth` metres, with names.
function rigObject(rig, depth) {
  const group = new THREE.Group();
  const verts = [];
  const centres = [], names = [];
  for (const cam of rig.cameras) {
    if (!cam.has_pose) continue;
    const R = cam.R, C = cam.centre;
    // Camera frame to world: x_world = R^T x_cam + C.
    const w = (xc, yc, zc) => toThree(
      R[0] * xc + R[3] * yc + R[6] * zc + C[0],
      R[1] * xc + R[4] * yc + R[7] * zc + C[1],
      R[2] * xc + R[5] * yc + R[8] * zc + C[2]);
    const corner = (u, v) => w(((u - cam.cx) / cam.fx) * depth, ((v - cam.cy) / cam.fy) * depth, depth);
    const o = toThree(C[0], C[1], C[2]);
    const W = cam.width - 0.5, H = cam.height - 0.5;
    const k = [corner(-0.5, -0.5), corner(W, -0.5), corner(W, H), corner(-0.5, H)];
    for (let i = 0; i < 4; ++i) verts.push(o, k[i], k[i], k[(i + 1) % 4]);
    // A small triangle on the image's top edge shows which way is up in the frame.
    const tm = corner(cam.width / 2, -0.5), tl = corner(cam.width * 0.4, -0.5), tr = corner(cam.width * 0.6, -0.5);
    const up = corner(cam.width / 2, -0.5 - cam.height * 0.12);
    verts.push(tl, up, up, tr, tl, tm);
    const l = label2d(cam.name, 'cam');
    l.position.copy(o).add(new THREE.Vector3(0, 0.12, 0));
    group.add(l);
    centres.push(o);
    names.push(cam.name);
  }
  const g = new THREE.BufferGeometry().setFromPoints(verts);
  group.add(new THREE.LineSegments(g, new THREE.LineBasicMaterial({ color: 0xffc14d })));
  group.userData.centres = centres;
  group.userData.names = names;
  return group;
}

export class View3D {
  constructor(container) {
    this.container = container;
    this.renderer = new THREE.WebGLRenderer({ antialias: true, preserveDrawingBuffer: true });
    this.renderer.setPixelRatio(window.devicePixelRatio || 1);
    this.renderer.setClearColor(0x14171c);
    container.appendChild(this.renderer.domElement);
    this.labelRenderer = new CSS2DRenderer();
    Object.assign(this.labelRenderer.domElement.style, { position: 'absolute', top: '0', left: '0', pointerEvents: 'none' });
    container.appendChild(this.labelRenderer.domElement);
    this.scene = new THREE.Scene();
    this.camera = new THREE.PerspectiveCamera(45, 1, 0.02, 500);
    this.controls = new OrbitControls(this.camera, this.renderer.domElement);
    this.controls.enableDamping = false;
    this.controls.addEventListener('change', () => this.render());
    this.scene.add(new THREE.HemisphereLight(0xffffff, 0x303040, 2.2));
    const sun = new THREE.DirectionalLight(0xffffff, 1.6);
    sun.position.set(3, 8, 4);
    this.scene.add(sun);
    this.floor = new THREE.Group();
    this.scene.add(this.floor);
    this.cameras = new THREE.Group();
    this.scene.add(this.cameras);
    this.markerLayers = [];
    this.skeletonLayers = [];
    this.setFloor(4);
    new ResizeObserver(() => this.resize()).observe(container);
    this.resize();
  }

  setFloor(halfSize) {
    this.floor.clear();
    const n = Math.ceil(halfSize) * 2;
    const grid = new THREE.GridHelper(n, n, 0x55606e, 0x2e353f);  // 1 m squares
    this.floor.add(grid);
    // World axes at the origin: X red, Y green, Z (up) blue.
    const ax = [[1, 0, 0, 0xe74c3c], [0, 1, 0, 0x2ecc71], [0, 0, 1, 0x4ea1ff]];
    for (const [x, y, z, col] of ax) {
      const g = new THREE.BufferGeometry().setFromPoints([new THREE.Vector3(), toThree(x * 0.5, y * 0.5, z * 0.5)]);
      this.floor.add(new THREE.Line(g, new THREE.LineBasicMaterial({ color: col })));
    }
  }

  addRig(rig) {
    const o = rigObject(rig, 0.25);
    this.cameras.add(o);
    let r = 0;
    for (const c of o.userData.centres) r = Math.max(r, Math.abs(c.x), Math.abs(c.z));
    if (r > 0) this.setFloor(Math.max(2, r));
  }

  addMarkers(item, data) {
    const l = new MarkerLayer(item, data, this.scene);
    this.markerLayers.push(l);
    return l;
  }

  addSkeleton(item, data) {
    const l = new SkeletonLayer(item, data, this.scene);
    this.skeletonLayers.push(l);
    return l;
  }

  // Looks from the front-left, above, at: 'volume' the cameras and everything drawn,
  // 'performer' the markers and skeletons of this frame, 'default' the performer with
  // about 5 m of the floor around (some cameras in view).
  frameAll(mode = 'default') {
    const box = new THREE.Box3();
    for (const l of [...this.markerLayers, ...this.skeletonLayers]) for (const v of l.visible) box.expandByPoint(v.pos);
    if (mode === 'volume' || box.isEmpty()) {
      for (const g of this.cameras.children) for (const c of g.userData.centres || []) box.expandByPoint(c);
    }
    if (box.isEmpty()) box.set(new THREE.Vector3(-1, 0, -1), new THREE.Vector3(1, 2, 1));
    const centre = box.getCenter(new THREE.Vector3());
    const minSize = mode === 'default' ? 5 : 1.5;
    const size = Math.max(box.getSize(new THREE.Vector3()).length(), minSize);
    const dist = (size / (2 * Math.tan((this.camera.fov * Math.PI) / 360))) * (mode === 'volume' ? 0.9 : 1.15);
    // From the front-left, turned to the azimuth furthest from any camera, so that no
    // camera's frustum sits between the eye and the performer.
    const camAz = [];
    for (const g of this.cameras.children) {
      for (const c of g.userData.centres || []) camAz.push(Math.atan2(c.x - centre.x, c.z - centre.z));
    }
    let az = Math.atan2(0.55, 0.75);
    if (camAz.length) {
      let best = -1;
      for (let i = -8; i <= 8; ++i) {
        const a = Math.atan2(0.55, 0.75) + (i * Math.PI) / 36;
        const gap = Math.min(...camAz.map((b) => Math.abs(Math.atan2(Math.sin(a - b), Math.cos(a - b)))));
        if (gap > best + 1e-6) best = gap, az = a;
      }
    }
    const dir = new THREE.Vector3(Math.sin(az) * 0.93, 0.38, Math.cos(az) * 0.93).normalize();
    this.camera.position.copy(centre).addScaledVector(dir, dist);
    this.controls.target.copy(centre);
    this.controls.update();
    this.render();
  }

  // Keyboard orbit: angles in radians, zoom as a factor of the distance.
  orbit(dAzimuth, dElevation) {
    const off = this.camera.position.clone().sub(this.controls.target);
    const s = new THREE.Spherical().setFromVector3(off);
    s.theta += dAzimuth;
    s.phi = Math.min(Math.PI - 0.05, Math.max(0.05, s.phi - dElevation));
    this.camera.position.copy(this.controls.target).add(new THREE.Vector3().setFromSpherical(s));
    this.controls.update();
  }

  zoom(factor) {
    const off = this.camera.position.clone().sub(this.controls.target).multiplyScalar(factor);
    this.camera.position.copy(this.controls.target).add(off);
    this.controls.update();
  }

  resize() {
    const w = this.container.clientWidth || 1, h = this.container.clientHeight || 1;
    this.renderer.setSize(w, h);
    this.labelRenderer.setSize(w, h);
    this.camera.aspect = w / h;
    this.camera.updateProjectionMatrix();
    this.render();
  }

  render() {
    this.renderer.render(this.scene, this.camera);
    this.labelRenderer.render(this.scene, this.camera);
  }

  // Camera centres with names, for tests.
  cameraPoints() {
    const out = [];
    for (const g of this.cameras.children) {
      (g.userData.centres || []).forEach((c, i) => out.push({ pos: c, name: g.userData.names[i] }));
    }
    return out;
  }

  // Page coordinates (CSS pixels) of points in the three.js frame, for tests.
  screenPoints(list) {
    const rect = this.renderer.domElement.getBoundingClientRect();
    return list.map((p) => {
      const v = p.pos.clone().project(this.camera);
      return {
        x: rect.left + ((v.x + 1) / 2) * rect.width, y: rect.top + ((1 - v.y) / 2) * rect.height,
        inView: Math.abs(v.x) <= 1 && Math.abs(v.y) <= 1 && v.z < 1, name: p.name,
      };
    });
  }
}
