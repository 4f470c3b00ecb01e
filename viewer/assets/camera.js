// Camera moves for the viewer: orbit, pan and dolly of a camera written as the scene file
// writes it ({eye, look, up, focal_length, width, height}). Only the camera moves here;
// the server ray casts.

export const add = (a, b) => [a[0] + b[0], a[1] + b[1], a[2] + b[2]];
export const sub = (a, b) => [a[0] - b[0], a[1] - b[1], a[2] - b[2]];
export const scale = (a, s) => [a[0] * s, a[1] * s, a[2] * s];
export const dot = (a, b) => a[0] * b[0] + a[1] * b[1] + a[2] * b[2];
export const cross = (a, b) => [a[1] * b[2] - a[2] * b[1], a[2] * b[0] - a[0] * b[2], a[0] * b[1] - a[1] * b[0]];
export const norm = (a) => Math.sqrt(dot(a, a));
export const normalize = (a) => scale(a, 1 / norm(a));

// Rotates v about the unit axis by angle (Rodrigues' formula).
export function rotate(v, axis, angle) {
  const c = Math.cos(angle), s = Math.sin(angle);
  return add(add(scale(v, c), scale(cross(axis, v), s)), scale(axis, dot(axis, v) * (1 - c)));
}

// The camera's right and up directions, as make_camera builds them (u and v).
export function frame(camera) {
  const w = scale(normalize(camera.look), -1);
  const up = camera.up;
  const v = normalize(sub(up, scale(w, dot(up, w))));
  return { u: cross(v, w), v, w };
}

// The camera turned about the pivot: yaw about the camera's up vector, pitch about its
// right vector. A pitch that would bring look within 2 degrees of up is not taken, so
// that up never becomes parallel to look.
export function orbit(camera, pivot, yaw, pitch) {
  const up = normalize(camera.up);
  let offset = rotate(sub(camera.eye, pivot), up, yaw);
  const right = frame({ ...camera, look: scale(offset, -1) }).u;
  const pitched = rotate(offset, right, pitch);
  if (Math.abs(dot(normalize(pitched), up)) < Math.cos(2 * Math.PI / 180)) offset = pitched;
  const eye = add(pivot, offset);
  return { ...camera, eye, look: sub(pivot, eye) };
}

// The camera and pivot moved sideways by (dx, dy) screen pixels of a view pixel_width wide,
// so that the pivot follows the pointer.
export function pan(camera, pivot, dx, dy, pixel_width) {
  const { u, v } = frame(camera);
  const distance = norm(sub(pivot, camera.eye));
  const per_pixel = distance * camera.width / (camera.focal_length * pixel_width);
  const shift = add(scale(u, -dx * per_pixel), scale(v, dy * per_pixel));
  return { camera: { ...camera, eye: add(camera.eye, shift) }, pivot: add(pivot, shift) };
}

// The camera moved towards the pivot (factor < 1) or away from it (factor > 1).
export function dolly(camera, pivot, factor) {
  const offset = sub(camera.eye, pivot);
  const distance = norm(offset);
  const scaled = Math.max(distance * factor, 1e-6);
  return { ...camera, eye: add(pivot, scale(offset, scaled / distance)) };
}
