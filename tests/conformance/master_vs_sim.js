// node-canopen (an independent CiA 301 stack) as the master against `ilcan sim`'s drives and IMU
// on real SocketCAN (run under can_bridge.py; see conformance_vcan.sh). Every check prints
// "ok - ..." or ends the run with "FAIL: ..." and exit 1.
//   NMT (reset communication → boot-up, start, pre-operational), heartbeat (0x1017 written,
//   node-canopen's consumer sees the states), SDO expedited and segmented upload and download,
//   the abort codes (0x06020000, 0x06090011, 0x06010002, 0x06070012/13, 0x06090030/31/32,
//   0x06040041, 0x06040042, 0x08000022, 0x06090030 for the CAN-ID of a valid PDO), EMCY (an
//   RPDO of the wrong length: 0x8210, its register equal to 0x1001, then the error reset), and
//   TPDO contents equal to the mapping read back by SDO, for a PDO node-canopen remapped by the
//   CiA 301 procedure and for the IMU's default TPDOs.
//   node master_vs_sim.js DRIVE_IFACE DRIVE_NODE IMU_IFACE IMU_NODE
'use strict';

const bus = require('./bus.js');  // first: it stands in for node-crc
const { Device, DataType, NmtState } = require('canopen');

const [driveIface, driveNodeText, imuIface, imuNodeText] = process.argv.slice(2);
const node = parseInt(driveNodeText, 10);
const imuNode = parseInt(imuNodeText, 10);
const MASTER = 0x7E;  // node-canopen's own id (no ilcan node uses it)
const SDO_TIMEOUT_MS = 2000;  // the guest is an emulated CPU: generous, never the limit tested

let checks = 0;
function fail(msg) {
  bus.log(`FAIL: ${msg}`);
  process.exit(1);
}
function ok(msg) {
  ++checks;
  bus.log(`ok - ${msg}`);
}
function hex(v, n) { return '0x' + (v >>> 0).toString(16).toUpperCase().padStart(n, '0'); }
const sleep = (ms) => new Promise((r) => setTimeout(r, ms));

const master = new Device({ id: MASTER });
const imuMaster = new Device({ id: MASTER });
master.eds.addSdoClientParameter(node, 0x600 + node, 0x580 + node);
imuMaster.eds.addSdoClientParameter(imuNode, 0x600 + imuNode, 0x580 + imuNode);
master.eds.addHeartbeatConsumer(node, 1000);
master.eds.addEmcyConsumer(0x80 + node);
bus.attach(master, driveIface);
bus.attach(imuMaster, imuIface);

// Every frame of both buses, with the time it arrived.
const heard = [];
bus.onFrame((iface, id, data) => heard.push({ iface, id, data, t: Date.now() }));
async function waitFrame(pred, ms, what) {
  const end = Date.now() + ms;
  for (let seen = 0; ;) {
    for (; seen < heard.length; ++seen) if (pred(heard[seen])) return heard[seen];
    if (Date.now() > end) fail(`no ${what} within ${ms} ms`);
    await sleep(5);
  }
}

const up = (dev, server, index, subIndex, dataType) =>
  dev.sdo.upload({ serverId: server, index, subIndex, dataType, timeout: SDO_TIMEOUT_MS });
const down = (dev, server, index, subIndex, data, dataType) =>
  dev.sdo.download({ serverId: server, index, subIndex, data, dataType, timeout: SDO_TIMEOUT_MS });
async function expectValue(dev, server, index, sub, type, want, what) {
  const v = await up(dev, server, index, sub, type);
  if (v !== want) fail(`${what} ${hex(index, 4)}:${sub} reads ${v}, expected ${want}`);
  return v;
}
async function expectAbort(promise, code, what) {
  try {
    await promise;
  } catch (e) {
    if (e.code === code) return ok(`${what}: abort ${hex(code, 8)} (${e.message})`);
    fail(`${what}: expected abort ${hex(code, 8)}, got ${e.code !== undefined ? hex(e.code, 8) : ''} ${e.message}`);
  }
  fail(`${what}: accepted, expected abort ${hex(code, 8)}`);
}

async function main() {
  master.start();
  imuMaster.start();

  // --- NMT and heartbeat ---------------------------------------------------------------------
  const mark = heard.length;
  master.nmt.resetCommunication(node);
  await waitFrame((f) => heard.indexOf(f) >= mark && f.id === 0x700 + node && f.data.length === 1 &&
                         f.data[0] === 0, 3000, `boot-up ${hex(0x700 + node, 3)}#00 after reset communication`);
  ok(`NMT reset communication: boot-up message from node ${node}`);
  const states = [];
  master.nmt.on('heartbeat', ({ deviceId, state }) => { if (deviceId === node) states.push(state); });
  await down(master, node, 0x1017, 0, 50, DataType.UNSIGNED16);
  await expectValue(master, node, 0x1017, 0, DataType.UNSIGNED16, 50, 'producer heartbeat');
  const hb0 = heard.length;
  await sleep(400);
  const beats = heard.slice(hb0).filter((f) => f.id === 0x700 + node);
  if (beats.length < 3) fail(`heartbeat: ${beats.length} heartbeats in 400 ms at 50 ms`);
  if (!beats.every((f) => f.data.length === 1 && f.data[0] === NmtState.PRE_OPERATIONAL))
    fail(`heartbeat: expected state 127 (pre-operational), got ${beats.map((f) => f.data[0])}`);
  ok(`heartbeat: ${beats.length} in 400 ms at 0x1017 = 50 ms, state pre-operational`);
  master.nmt.startNode(node);
  await waitFrame((f) => f.id === 0x700 + node && f.data[0] === NmtState.OPERATIONAL, 1000,
                  'heartbeat in operational after NMT start');
  if (!states.includes(NmtState.OPERATIONAL))
    fail(`node-canopen's heartbeat consumer did not see operational (${states})`);
  ok('NMT start: the heartbeat says operational, node-canopen\'s consumer saw it');
  master.nmt.enterPreOperational(node);
  await waitFrame((f) => f.id === 0x700 + node && f.data[0] === NmtState.PRE_OPERATIONAL, 1000,
                  'heartbeat in pre-operational');
  ok('NMT enter pre-operational');

  // --- SDO: expedited and segmented ----------------------------------------------------------
  await expectValue(master, node, 0x1000, 0, DataType.UNSIGNED32, 0x00020192, 'device type');
  const vendor = await up(master, node, 0x1018, 1, DataType.UNSIGNED32);
  ok(`expedited upload: 0x1000 = ${hex(0x00020192, 8)} (CiA 402 servo), 0x1018:1 = ${hex(vendor, 8)}`);
  const name = await up(master, node, 0x1008, 0, DataType.VISIBLE_STRING);
  if (name !== 'ilcan sim drive') fail(`segmented upload 0x1008 = '${name}'`);
  ok(`segmented upload: 0x1008 = '${name}'`);
  const label = 'joint 1, cabinet A, slot 3';  // 26 bytes: 4 segments
  await down(master, node, 0x2000, 0, label, DataType.VISIBLE_STRING);
  const back = await up(master, node, 0x2000, 0, DataType.VISIBLE_STRING);
  if (back !== label) fail(`segmented download 0x2000 read back '${back}'`);
  ok(`segmented download and upload: 0x2000 = '${back}' (${label.length} bytes)`);
  await down(master, node, 0x6072, 0, 1500, DataType.UNSIGNED16);
  await expectValue(master, node, 0x6072, 0, DataType.UNSIGNED16, 1500, 'max torque');
  ok('expedited download: 0x6072 = 1500, read back');

  // --- Abort codes ---------------------------------------------------------------------------
  await expectAbort(up(master, node, 0x5555, 0, DataType.UNSIGNED8), 0x06020000, 'upload of a missing object');
  await expectAbort(up(master, node, 0x1018, 9, DataType.UNSIGNED32), 0x06090011, 'upload of a missing subindex');
  await expectAbort(down(master, node, 0x6041, 0, 6, DataType.UNSIGNED16), 0x06010002, 'download to read-only 0x6041');
  await expectAbort(down(master, node, 0x6072, 0, 1000, DataType.UNSIGNED32), 0x06070012, 'U32 into U16 0x6072');
  await expectAbort(down(master, node, 0x6065, 0, 1000, DataType.UNSIGNED16), 0x06070013, 'U16 into U32 0x6065');
  await expectAbort(down(master, node, 0x605A, 0, 9, DataType.INTEGER16), 0x06090031, 'quick stop option 9');
  await expectAbort(down(master, node, 0x605A, 0, -1, DataType.INTEGER16), 0x06090032, 'quick stop option -1');
  await expectAbort(down(master, node, 0x6060, 0, 8, DataType.INTEGER8), 0x06090030, 'mode 8 (CST only)');
  // PDO rules (CiA 301 §7.5.2.35/36) on TPDO2 (0x1801/0x1A01, not valid at 0x280 + node).
  await expectAbort(down(master, node, 0x1A00, 0, 0, DataType.UNSIGNED8), 0x08000022, 'mapping of the valid TPDO1');
  await expectAbort(down(master, node, 0x1800, 1, 0x80000190 + node, DataType.UNSIGNED32), 0x06090030,
                    'new CAN-ID in the write that invalidates TPDO1');
  await down(master, node, 0x1A01, 0, 0, DataType.UNSIGNED8);
  await expectAbort(down(master, node, 0x1A01, 1, 0x60650020, DataType.UNSIGNED32), 0x06040041, 'mapping 0x6065 (not mappable)');
  await down(master, node, 0x1A01, 1, 0x60640020, DataType.UNSIGNED32);
  await down(master, node, 0x1A01, 2, 0x606C0020, DataType.UNSIGNED32);
  await down(master, node, 0x1A01, 3, 0x60410010, DataType.UNSIGNED32);
  await expectAbort(down(master, node, 0x1A01, 0, 3, DataType.UNSIGNED8), 0x06040042, '80 bits in TPDO2');

  // --- TPDO2 remapped by node-canopen, contents against the mapping read back by SDO ----------
  await down(master, node, 0x1A01, 1, 0x60410010, DataType.UNSIGNED32);  // statusword
  await down(master, node, 0x1A01, 2, 0x60610008, DataType.UNSIGNED32);  // mode display
  await down(master, node, 0x1A01, 3, 0x60720010, DataType.UNSIGNED32);  // max torque
  await down(master, node, 0x1A01, 0, 3, DataType.UNSIGNED8);
  await down(master, node, 0x1801, 2, 1, DataType.UNSIGNED8);
  await down(master, node, 0x1801, 1, 0x280 + node, DataType.UNSIGNED32);  // valid
  ok('TPDO2 remapped by the CiA 301 procedure (invalid, count 0, entries, count, valid)');
  async function checkTpdo(dev, server, iface, n, what) {
    // dev: the node-canopen master of iface
    const comm = 0x1800 + n - 1, map = 0x1A00 + n - 1;
    const cob = (await up(dev, server, comm, 1, DataType.UNSIGNED32)) & 0x7FF;
    const count = await up(dev, server, map, 0, DataType.UNSIGNED8);
    const entries = [];
    for (let i = 1; i <= count; ++i) entries.push(await up(dev, server, map, i, DataType.UNSIGNED32));
    const mark = heard.length;
    bus.send(iface, 0x080, []);  // SYNC
    const f = await waitFrame((x) => heard.indexOf(x) >= mark && x.iface === iface && x.id === cob, 2000,
                              `${what} (${hex(cob, 3)}) after SYNC`);
    let bits = 0;
    const fields = [];
    for (const e of entries) {
      const idx = e >>> 16, sub = (e >>> 8) & 0xFF, len = e & 0xFF;
      if (len % 8) fail(`${what}: entry ${hex(e, 8)} is not byte-aligned`);
      const bytes = f.data.subarray(bits / 8, bits / 8 + len / 8);
      fields.push({ idx, sub, len, bytes });
      bits += len;
    }
    if (f.data.length * 8 !== bits)
      fail(`${what}: ${f.data.length} bytes on the bus, the mapping read back says ${bits / 8}`);
    return { fields, frame: f };
  }
  master.nmt.startNode(node);
  await waitFrame((f) => f.id === 0x700 + node && f.data[0] === NmtState.OPERATIONAL, 1000, 'operational');
  const t2 = await checkTpdo(master, node, driveIface, 2, 'TPDO2');
  for (const fl of t2.fields) {  // these objects do not change by themselves: equal by SDO
    const type = { 8: DataType.UNSIGNED8, 16: DataType.UNSIGNED16, 32: DataType.UNSIGNED32 }[fl.len];
    const sdo = await up(master, node, fl.idx, fl.sub, type);
    const pdo = fl.bytes.readUIntLE(0, fl.len / 8);
    if ((sdo >>> 0) !== pdo) fail(`TPDO2 ${hex(fl.idx, 4)}:${fl.sub}: PDO ${hex(pdo, fl.len / 4)}, SDO ${hex(sdo, fl.len / 4)}`);
  }
  ok(`TPDO2 ${t2.frame.data.toString('hex')}: ${t2.fields.length} fields equal to their SDO reads ` +
     `(0x6041, 0x6061, 0x6072 = 1500)`);
  const t1 = await checkTpdo(master, node, driveIface, 1, 'TPDO1');
  const sw = t1.fields.find((x) => x.idx === 0x6041);
  if (!sw || sw.bytes.readUInt16LE(0) !== await up(master, node, 0x6041, 0, DataType.UNSIGNED16))
    fail('TPDO1 statusword differs from 0x6041');
  ok(`TPDO1 ${t1.frame.data.toString('hex')}: length and layout as 0x1A00 reads back, statusword = 0x6041`);

  // --- EMCY: an RPDO of the wrong length ------------------------------------------------------
  const emcys = [];
  master.emcy.on('emergency', ({ cobId, em }) => { if (cobId === 0x80 + node) emcys.push(em); });
  bus.send(driveIface, 0x200 + node, [0x06]);  // RPDO1 maps 4 bytes
  await waitFrame(() => emcys.length >= 1, 2000, 'EMCY for a 1-byte RPDO1');
  const reg = await up(master, node, 0x1001, 0, DataType.UNSIGNED8);
  if (emcys[0].code !== 0x8210) fail(`EMCY code ${hex(emcys[0].code, 4)}, expected 0x8210`);
  if (emcys[0].register !== reg) fail(`EMCY register ${hex(emcys[0].register, 2)}, 0x1001 = ${hex(reg, 2)}`);
  ok(`EMCY 0x8210 (PDO length) with register ${hex(reg, 2)} = 0x1001`);
  bus.send(driveIface, 0x200 + node, [0x06]);
  await sleep(200);
  if (emcys.length !== 1) fail(`a second short RPDO sent another EMCY (${emcys.length})`);
  bus.send(driveIface, 0x200 + node, [0x00, 0x00, 0x00, 0x00]);
  await waitFrame(() => emcys.length >= 2, 2000, 'error-reset EMCY after a right RPDO1');
  if (emcys[1].code !== 0 || emcys[1].register !== 0)
    fail(`second EMCY ${hex(emcys[1].code, 4)} register ${hex(emcys[1].register, 2)}, expected 0x0000 / 0x00`);
  await expectValue(master, node, 0x1001, 0, DataType.UNSIGNED8, 0, 'error register after the reset');
  ok('one EMCY per error; the right length again: error reset 0x0000, 0x1001 = 0');
  master.nmt.stopNode(node);

  // --- The IMU node ----------------------------------------------------------------------------
  await expectValue(imuMaster, imuNode, 0x1018, 0, DataType.UNSIGNED8, 4, 'IMU identity entries');
  imuMaster.nmt.startNode(imuNode);
  await sleep(100);
  for (const n of [1, 2]) {
    const t = await checkTpdo(imuMaster, imuNode, imuIface, n, `IMU TPDO${n}`);
    ok(`IMU TPDO${n} ${t.frame.data.toString('hex')}: length and layout as 0x1A0${n - 1} reads back ` +
       `(${t.fields.map((x) => hex(x.idx, 4) + ':' + x.sub).join(' ')})`);
  }
  imuMaster.nmt.stopNode(imuNode);
  bus.log(`conformance: node-canopen as master, ${checks} checks passed`);
  process.exit(0);
}

main().catch((e) => fail(`${e.stack || e}`));
