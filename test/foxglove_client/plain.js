'use strict';
// A decoded ROS 2 message as plain JSON: typed arrays as arrays, NaN and infinities as strings
// ("NaN", "Infinity"), 64-bit integers as decimal strings.
function plain(value) {
  if (ArrayBuffer.isView(value)) return Array.from(value, plain);
  if (Array.isArray(value)) return value.map(plain);
  if (typeof value === 'number' && !Number.isFinite(value)) return String(value);
  if (typeof value === 'bigint') return value.toString();
  if (value && typeof value === 'object') {
    const out = {};
    for (const [k, v] of Object.entries(value)) out[k] = plain(v);
    return out;
  }
  return value;
}

module.exports = { plain };
