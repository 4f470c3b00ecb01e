// The viewer page: sends camera changes, shows the frames the server ray casts, probes pixels.
import { dolly, orbit, pan } from "/camera.js";

const resolutions = [[320, 180], [640, 360], [960, 540], [1280, 720], [1600, 900], [1920, 1080]];
const preview_allowed = location.hash !== "#no-preview";  // the fragment is never sent to the server
const settle_ms = 150;        // no move for this long: the full-resolution frame
const status_every_ms = 250;  // how often the page asks whether the scene file changed
// Two frames in flight: the server renders the next while the last one travels and is drawn.
const max_in_flight = 2;

const canvas = document.getElementById("view");
const context = canvas.getContext("2d");
const element = (id) => document.getElementById(id);

// Everything the page knows; tests read it through window.raycastViewer.
const state = {
  client: Math.random().toString(36).slice(2, 12),
  seq: 0,
  pass: "id",
  size: [640, 360],
  camera: null,        // as the scene file writes it
  file_camera: null,   // the scene file's own camera, for reset
  file_pivot: null,    // the point orbits turn about: the server's default_orbit_centre
  pivot: null,
  version: 0,
  attempts: -1,
  error: "",
  in_flight: 0,        // frame requests sent and not yet answered
  wanted: false,       // a newer camera waits for a frame to come back
  drawn_seq: 0,        // the newest frame drawn; an older one arriving late is not drawn
  moving: false,
  settle_timer: 0,
  frames: 0,           // frames drawn
  full_frames: 0,      // full-resolution frames drawn
  last_frame: null,
  frame_times: [],
  probe_pinned: false,
  probe_in_flight: false,
  probe_wanted: null,
  probe: null,
};
window.raycastViewer = state;

const number_text = (x) => String(x);
const vector_text = (v) => v.map(number_text).join(",");

function camera_params(camera) {
  return {
    eye: vector_text(camera.eye), look: vector_text(camera.look), up: vector_text(camera.up),
    focal_length: number_text(camera.focal_length), plane_width: number_text(camera.width),
    plane_height: number_text(camera.height),
  };
}

function show_error(text) {
  const banner = element("error");
  banner.textContent = text;
  banner.hidden = text === "";
}

// Asks for a frame of the current camera. At most max_in_flight frames are in flight; cameras
// that come meanwhile are folded into one request for the newest, sent when a frame arrives.
async function request_frame() {
  if (!state.camera) return;
  if (state.in_flight >= max_in_flight) { state.wanted = true; return; }
  state.in_flight += 1;
  state.wanted = false;
  const preview = state.moving && preview_allowed && state.size[0] >= 640;
  const [width, height] = preview ? [state.size[0] >> 1, state.size[1] >> 1] : state.size;
  const seq = ++state.seq;
  const params = new URLSearchParams({
    ...camera_params(state.camera), width, height, pass: state.pass, client: state.client, seq,
  });
  const sent = performance.now();
  try {
    const response = await fetch("/api/frame?" + params);
    if (response.status === 200 && seq > state.drawn_seq) {
      state.drawn_seq = seq;
      const pixels = new Uint8Array(await response.arrayBuffer());
      draw(pixels, width, height, Number(response.headers.get("X-Raycast-Channels")));
      state.frames += 1;
      if (!preview) state.full_frames += 1;
      state.last_frame = {
        seq, width, height, pass: state.pass, preview,
        version: Number(response.headers.get("X-Raycast-Scene-Version")),
        render_ms: Number(response.headers.get("X-Raycast-Render-Ms")),
        round_trip_ms: performance.now() - sent,
      };
      count_frame();
    } else if (response.status !== 200 && response.status !== 204) {
      show_error(await response.text());
    }
  } catch (failure) {
    show_error("raycast view: the server is not answering (" + failure.message + ")");
  } finally {
    state.in_flight -= 1;
  }
  if (state.wanted || (!state.moving && state.last_frame && state.last_frame.preview)) request_frame();
}

function draw(pixels, width, height, channels) {
  const image = new ImageData(width, height);
  for (let k = 0, p = 0; k < width * height; k += 1, p += channels) {
    image.data[4 * k] = pixels[p];
    image.data[4 * k + 1] = pixels[channels === 3 ? p + 1 : p];
    image.data[4 * k + 2] = pixels[channels === 3 ? p + 2 : p];
    image.data[4 * k + 3] = 255;
  }
  const [full_width, full_height] = state.size;
  if (canvas.width !== full_width || canvas.height !== full_height) {
    canvas.width = full_width;
    canvas.height = full_height;
  }
  if (width === full_width && height === full_height) {
    context.putImageData(image, 0, 0);
    return;
  }
  // A preview: drawn small, then scaled up without smoothing.
  const small = new OffscreenCanvas(width, height);
  small.getContext("2d").putImageData(image, 0, 0);
  context.imageSmoothingEnabled = false;
  context.drawImage(small, 0, 0, full_width, full_height);
}

function count_frame() {
  const now = performance.now();
  state.frame_times.push(now);
  while (state.frame_times.length && state.frame_times[0] < now - 1000) state.frame_times.shift();
  element("fps").textContent = state.frame_times.length + " frames/s";
}

// A camera change: a preview now, the full frame once the camera has stood still.
function moved() {
  state.moving = true;
  clearTimeout(state.settle_timer);
  state.settle_timer = setTimeout(() => { state.moving = false; request_frame(); }, settle_ms);
  show_camera();
  request_frame();
}

function show_camera() {
  element("camera-json").textContent = JSON.stringify({ camera: state.camera }, null, 2);
}

function reset_camera() {
  state.camera = structuredClone(state.file_camera);
  state.pivot = state.file_pivot;
  show_camera();
  request_frame();
}

async function probe(row, col) {
  const [width, height] = state.size;
  const params = new URLSearchParams({ ...camera_params(state.camera), width, height, row, col });
  const response = await fetch("/api/probe?" + params);
  return response.ok ? response.json() : null;
}

// Probes the pixel under the pointer; one probe in flight, the newest pixel next.
async function probe_pointer(row, col) {
  if (state.probe_in_flight) { state.probe_wanted = [row, col]; return; }
  state.probe_in_flight = true;
  try {
    const hit = await probe(row, col);
    if (hit) show_probe(hit);
  } finally {
    state.probe_in_flight = false;
  }
  if (state.probe_wanted) {
    const [next_row, next_col] = state.probe_wanted;
    state.probe_wanted = null;
    probe_pointer(next_row, next_col);
  }
}

function show_probe(hit) {
  state.probe = hit;
  const vector = (v) => "(" + v.map(number_text).join(", ") + ")";
  element("probe-pixel").textContent = "row " + hit.row + ", col " + hit.col;
  element("probe-object").textContent = hit.hit ? String(hit.object) : "nothing hit";
  element("probe-type").textContent = hit.hit ? hit.type : "-";
  element("probe-triangle").textContent = hit.hit ? String(hit.triangle) : "-";
  element("probe-t").textContent = hit.hit ? number_text(hit.t) : "-";
  element("probe-point").textContent = hit.hit ? vector(hit.point) : "-";
  element("probe-normal").textContent = hit.hit ? vector(hit.normal) : "-";
}

function pixel_under(event) {
  const box = canvas.getBoundingClientRect();
  const [width, height] = state.size;
  const col = Math.min(width - 1, Math.max(0, Math.floor((event.clientX - box.left) * width / box.width)));
  const row = Math.min(height - 1, Math.max(0, Math.floor((event.clientY - box.top) * height / box.height)));
  return [row, col];
}

function set_pass(pass) {
  state.pass = pass;
  for (const button of document.querySelectorAll("#passes button"))
    button.classList.toggle("active", button.dataset.pass === pass);
  request_frame();
}

function set_size(width, height) {
  state.size = [width, height];
  element("resolution").value = width + "x" + height;
  request_frame();
}

async function save_scene() {
  const response = await fetch("/api/scene");
  if (!response.ok) return show_error(await response.text());
  const scene = await response.json();
  scene.camera = state.camera;
  const link = document.createElement("a");
  link.href = URL.createObjectURL(new Blob([JSON.stringify(scene, null, 2) + "\n"], { type: "application/json" }));
  link.download = element("scene-name").textContent || "scene.json";
  link.click();
  setTimeout(() => URL.revokeObjectURL(link.href), 1000);
}

// The scene file is watched by the server; the page asks for its version and last error.
async function poll_status() {
  try {
    const response = await fetch("/api/status");
    if (response.ok) apply_status(await response.json());
  } catch (failure) {
    show_error("raycast view: the server is not answering (" + failure.message + ")");
  }
  setTimeout(poll_status, status_every_ms);
}

function apply_status(status) {
  element("scene-name").textContent = status.scene;
  element("scene-info").textContent = status.objects + " objects, " + status.triangles + " triangles";
  if (status.attempts !== state.attempts) {
    state.attempts = status.attempts;
    state.error = status.error;
    show_error(status.error);
  }
  if (status.version === state.version) return;
  const first = state.version === 0;
  state.version = status.version;
  // A camera edited in the file takes over; otherwise the page keeps the camera it has.
  const file_camera_changed = JSON.stringify(status.camera) !== JSON.stringify(state.file_camera);
  state.file_camera = status.camera;
  state.file_pivot = status.pivot;
  if (first) {
    const size = [status.width, status.height];
    fill_resolutions(size);
    state.size = size;
    element("resolution").value = size[0] + "x" + size[1];
  }
  if (first || file_camera_changed) {
    reset_camera();
  } else {
    request_frame();
  }
}

function fill_resolutions(size) {
  const choices = resolutions.slice();
  if (!choices.some(([w, h]) => w === size[0] && h === size[1])) choices.push(size);
  const select = element("resolution");
  for (const [w, h] of choices) select.add(new Option(w + "\u00d7" + h, w + "x" + h));
}

// Pointer: drag orbits, right- or shift-drag pans, the wheel dollies, hover probes.
let drag = null;
canvas.addEventListener("contextmenu", (event) => event.preventDefault());
canvas.addEventListener("pointerdown", (event) => {
  if (!state.camera || !state.pivot) return;
  canvas.setPointerCapture(event.pointerId);
  drag = { x: event.clientX, y: event.clientY, mode: event.button === 2 || event.shiftKey ? "pan" : "orbit", moved: false };
});
canvas.addEventListener("pointermove", (event) => {
  if (!drag) {
    if (!state.probe_pinned && state.camera) probe_pointer(...pixel_under(event));
    return;
  }
  const dx = event.clientX - drag.x, dy = event.clientY - drag.y;
  if (dx === 0 && dy === 0) return;
  drag.x = event.clientX;
  drag.y = event.clientY;
  drag.moved = true;
  if (drag.mode === "orbit") {
    state.camera = orbit(state.camera, state.pivot, -dx * 0.01, -dy * 0.01);
  } else {
    const moved_camera = pan(state.camera, state.pivot, dx, dy, canvas.getBoundingClientRect().width);
    state.camera = moved_camera.camera;
    state.pivot = moved_camera.pivot;
  }
  moved();
});
canvas.addEventListener("pointerup", (event) => {
  if (drag && !drag.moved) {
    state.probe_pinned = !state.probe_pinned;
    element("probe-pinned").hidden = !state.probe_pinned;
    probe_pointer(...pixel_under(event));
  }
  drag = null;
});
canvas.addEventListener("wheel", (event) => {
  event.preventDefault();
  if (!state.camera || !state.pivot) return;
  state.camera = dolly(state.camera, state.pivot, Math.exp(event.deltaY * 0.001));
  moved();
}, { passive: false });

const pass_keys = { "1": "id", i: "id", "2": "depth", d: "depth", "3": "normal", n: "normal" };
document.addEventListener("keydown", (event) => {
  if (event.target instanceof HTMLSelectElement || event.ctrlKey || event.metaKey || event.altKey) return;
  if (pass_keys[event.key]) set_pass(pass_keys[event.key]);
  else if (event.key === "r") reset_camera();
});
for (const button of document.querySelectorAll("#passes button"))
  button.addEventListener("click", () => set_pass(button.dataset.pass));
element("resolution").addEventListener("change", (event) => {
  const [width, height] = event.target.value.split("x").map(Number);
  set_size(width, height);
});
element("reset").addEventListener("click", reset_camera);
element("save").addEventListener("click", save_scene);

set_pass("id");
poll_status();
