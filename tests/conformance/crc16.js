// Stands in for npm `node-crc`, node-canopen's one native add-on (setup.sh installs without
// running install scripts: no compiler run, no headers fetched). node-canopen calls
// crc(16, false, 0x1021, 0, 0, 0, 0, 0, data) for the SDO block transfer CRC (CiA 301
// §7.2.4.3.16: CRC-16/XMODEM, polynomial 0x1021, initial 0, no reflection, no final xor) and
// reads the result with readUInt16BE. Only that form is implemented; anything else throws.
'use strict';

function crc(width, reflect, poly, init, xorOut, a, b, c, data) {
  if (width !== 16 || reflect || poly !== 0x1021 || init !== 0 || xorOut !== 0)
    throw new Error('crc16.js: only CRC-16/XMODEM (as node-canopen uses it) is implemented');
  let v = 0;
  for (const byte of data) {
    v ^= byte << 8;
    for (let i = 0; i < 8; ++i) v = (v & 0x8000) ? ((v << 1) ^ 0x1021) & 0xFFFF : (v << 1) & 0xFFFF;
  }
  const out = Buffer.alloc(2);
  out.writeUInt16BE(v);
  return out;
}

module.exports = { crc };
