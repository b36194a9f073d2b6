// The camera view: one camera's frame of a session with its 2D detections (rings) and
// the 3D markers of the opened marker files reprojected into it (dots, with labels).
// Requests are coalesced: while one is in flight only the latest wanted frame is kept.
import { labelColor, cssColor } from './colors.js';

export class CameraView {
  constructor(canvas, info) {
    this.canvas = canvas;
    this.ctx = canvas.getContext('2d');
    this.info = info;
    this.busy = false;
    this.want = null;
    this.showLabels = false;
    this.last = null;
  }

  request(session, camera, frame) {
    this.want = { session, camera, frame };
    if (!this.busy) this.next();
  }

  async next() {
    if (!this.want) return;
    const w = this.want;
    this.want = null;
    this.busy = true;
    try {
      const q = `camera=${w.camera}&frame=${w.frame}`;
      const r = await fetch(`/api/session/${w.session}/view?${q}`);
      if (!r.ok) throw new Error(`camera view: ${(await r.json()).error}`);
      const view = await r.json();
      let img = null;
      if (view.has_image) {
        const ir = await fetch(`/api/session/${w.session}/image?${q}`);
        if (ir.ok) {
          img = { w: Number(ir.headers.get('X-Width')), h: Number(ir.headers.get('X-Height')), data: new Uint8Array(await ir.arrayBuffer()) };
        }
      }
      this.last = { view, img };
      this.draw();
    } catch (e) {
      console.error(e);
    } finally {
      this.busy = false;
      if (this.want) this.next();
    }
  }

  draw() {
    if (!this.last) return;
    const { view, img } = this.last;
    const W = img ? img.w : view.width || 1280, H = img ? img.h : view.height || 1024;
    if (this.canvas.width !== W || this.canvas.height !== H) {
      this.canvas.width = W;
      this.canvas.height = H;
    }
    const ctx = this.ctx;
    if (img) {
      const id = ctx.createImageData(W, H);
      for (let i = 0, j = 0; i < img.data.length; ++i, j += 4) {
        const v = img.data[i];
        id.data[j] = id.data[j + 1] = id.data[j + 2] = v;
        id.data[j + 3] = 255;
      }
      ctx.putImageData(id, 0, 0);
    } else {
      ctx.fillStyle = '#050608';
      ctx.fillRect(0, 0, W, H);
    }
    const s = Math.max(1, W / 480);  // strokes stay visible when the canvas is scaled down
    ctx.lineWidth = 1.5 * s;
    ctx.strokeStyle = '#3fe0ff';
    for (const [x, y] of view.detections) {
      ctx.beginPath();
      ctx.arc(x, y, 5 * s, 0, 2 * Math.PI);
      ctx.stroke();
    }
    ctx.font = `${Math.round(9 * s)}px system-ui, sans-serif`;
    for (const p of view.projected) {
      ctx.fillStyle = cssColor(labelColor(p.label));
      ctx.beginPath();
      ctx.arc(p.x, p.y, 2.2 * s, 0, 2 * Math.PI);
      ctx.fill();
      if (this.showLabels) ctx.fillText(p.label, p.x + 4 * s, p.y - 4 * s);
    }
    this.info.textContent = `${view.camera}, frame ${view.frame}: ${view.detections.length} detections, ` +
      `${view.projected.length} markers reprojected${img ? '' : ' (no image stored: detections only)'}`;
    this.canvas.dataset.detections = String(view.detections.length);
    this.canvas.dataset.projected = String(view.projected.length);
  }
}
