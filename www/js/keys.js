// "Drive it yourself": the keyboard as a pedal and an indicator.

const UP = new Set(['ArrowUp', 'KeyW']);
const DOWN = new Set(['ArrowDown', 'KeyS']);
const LEFT = new Set(['ArrowLeft', 'KeyA']);
const RIGHT = new Set(['ArrowRight', 'KeyD']);

export class Keyboard {
  constructor() {
    this.held = new Set();
    this.lane = 0;
  }

  attach(target) {
    target.addEventListener('keydown', (e) => {
      if (e.target instanceof HTMLInputElement || e.target instanceof HTMLSelectElement) return;
      const k = e.code;
      if (UP.has(k) || DOWN.has(k) || LEFT.has(k) || RIGHT.has(k) || k === 'Space') e.preventDefault();
      if (!e.repeat && LEFT.has(k)) this.lane = -1;
      if (!e.repeat && RIGHT.has(k)) this.lane = 1;
      this.held.add(k);
    });
    target.addEventListener('keyup', (e) => this.held.delete(e.code));
    target.addEventListener('blur', () => this.held.clear());
  }

  /** The pedal in [-1, 1] (held keys) and a lane change asked since the last read. */
  read() {
    const has = (set) => [...set].some((k) => this.held.has(k));
    let pedal = 0;
    if (has(UP)) pedal += 0.5;
    if (has(DOWN)) pedal -= 0.7;
    if (this.held.has('Space')) pedal = -1;
    const lane = this.lane;
    this.lane = 0;
    return { pedal, lane };
  }
}
