// The node side of can_bridge.py: node-canopen Devices on the bridged vcan buses.
// attach(device, iface) puts a Device on an interface: every frame of that bus reaches
// device.receive() (frames of other Devices of this process on the same bus included, as on a
// real bus), and what the device sends goes out through the bridge. onFrame(fn) lets a test see
// every frame of every bus: fn(iface, id, data); send(iface, id, data) puts a raw frame out.
'use strict';

// node-canopen requires the native `node-crc`, which setup.sh does not build: crc16.js answers
// for it. Required before 'canopen' (every test script requires this file first).
const Module = require('module');
const resolve = Module._resolveFilename;
Module._resolveFilename = function (request, ...rest) {
  if (request === 'node-crc') return require.resolve('./crc16.js');
  return resolve.call(this, request, ...rest);
};

const readline = require('readline');

const devices = [];  // {device, iface}
const listeners = [];

function deliver(iface, id, data, from) {
  for (const d of devices)
    if (d.iface === iface && d.device !== from) d.device.receive({ id, data });
  for (const fn of listeners) fn(iface, id, data);
}

function attach(device, iface) {
  devices.push({ device, iface });
  device.addListener('message', ({ id, data }) => {
    const hex = Buffer.from(data).toString('hex').toUpperCase();
    process.stdout.write(`TX ${iface} ${id.toString(16).toUpperCase().padStart(3, '0')}#${hex}\n`);
    deliver(iface, id, Buffer.from(data), device);  // the other local devices hear it too
  });
}

function onFrame(fn) { listeners.push(fn); }

//! Sends a raw frame (a SYNC, a malformed PDO) on iface, past node-canopen.
function send(iface, id, data) {
  const hex = Buffer.from(data).toString('hex').toUpperCase();
  process.stdout.write(`TX ${iface} ${id.toString(16).toUpperCase().padStart(3, '0')}#${hex}\n`);
  deliver(iface, id, Buffer.from(data), null);
}

readline.createInterface({ input: process.stdin }).on('line', (line) => {
  const m = /^(\S+) ([0-9A-F]{3})#([0-9A-F]*)$/.exec(line);
  if (!m) return;
  deliver(m[1], parseInt(m[2], 16), Buffer.from(m[3], 'hex'), null);
});

//! Prints to the test's output (stdout lines that are not TX lines).
function log(...args) { process.stdout.write(args.join(' ') + '\n'); }

module.exports = { attach, onFrame, send, log };
