#!/usr/bin/env node
// The test autopilot: PX4's end of a MAVLink v2 link over loopback UDP, written with npm's
// node-mavlink (a codec that is not ours), for test/drivers/test_mavlink_peer.cpp.
//
//   node peer.js --modules DIR --to PORT     DIR: the node_modules that hold node-mavlink;
//                                            PORT: alight's (udpin) port on 127.0.0.1
//
// It sends from an ephemeral port of its own, as PX4 SITL does from 14580 to 14540:
//   HEARTBEAT (a PX4 quadrotor, sysid 1 compid 1) at heartbeat_hz; ODOMETRY at odometry_hz
//   along a circle (LOCAL_NED / BODY_FRD, stamped with its own clock: ns since it started);
//   EXTENDED_SYS_STATE (in the air) and MISSION_CURRENT with the heartbeat; a TIMESYNC answer
//   to every request (tc1 = its clock); a COMMAND_ACK (ACCEPTED) to every COMMAND_LONG.
// It decodes everything alight sends with node-mavlink, whose splitter checks each CRC, and
// keeps per-message counts and arrival times.
//
// Control: JSON lines on stdin, JSON lines on stdout.
//   {"cmd":"config", heartbeat_hz, odometry_hz, radius, omega, down}   start (or change) streams
//   {"cmd":"encode","name":"ODOMETRY","fields":{...},"seq":n,"port":p} serialize with
//        node-mavlink (C field names) and send to 127.0.0.1:p; answers {"event":"encoded","hex"}
//   {"cmd":"echo","on":true,"passive":true}   answer every frame received with
//        {"event":"decoded",...}; passive: and nothing else (no acks, no TIMESYNC answers)
//   {"cmd":"silence"}                 stop sending anything; answers the last HEARTBEAT's time
//   {"cmd":"stats","name":"LANDING_TARGET","from_s":0.5,"window_s":10}   counts, rates, checks
//   {"cmd":"quit"}
// Times in answers are CLOCK_MONOTONIC ns (process.hrtime on Linux), as strings.
'use strict';

const path = require('path');
const dgram = require('dgram');
const readline = require('readline');

const args = {};
for (let i = 2; i + 1 < process.argv.length; i += 2) args[process.argv[i].replace(/^--/, '')] = process.argv[i + 1];
const mavlink = require(path.join(args.modules, 'node-mavlink'));
const alightPort = Number(args.to);

const REGISTRY = { ...mavlink.minimal.REGISTRY, ...mavlink.common.REGISTRY };
const BY_NAME = {};
for (const clazz of Object.values(REGISTRY)) BY_NAME[clazz.MSG_NAME] = clazz;

const boot = process.hrtime.bigint();
const mono = () => process.hrtime.bigint();
const clockNs = () => mono() - boot;  // the autopilot's clock

function out(obj) {
  process.stdout.write(JSON.stringify(obj, (k, v) => (typeof v === 'bigint' ? v.toString() : v)) + '\n');
}

const protocol = new mavlink.MavLinkProtocolV2(1, 1);
let seq = 0;
let silent = false;
let lastHeartbeatMono = 0n;
const sock = dgram.createSocket('udp4');

function send(msg, port = alightPort) {
  const buf = protocol.serialize(msg, seq++ & 255);
  sock.send(buf, port, '127.0.0.1');
  return buf;
}

// Fields by their C names (as common.xml), 64-bit integers as strings.
function toJson(data, clazz) {
  const f = {};
  for (const field of clazz.FIELDS) f[field.source] = data[field.name];
  return f;
}
function fromJson(fields, clazz) {
  const msg = new clazz();
  for (const field of clazz.FIELDS) {
    if (!(field.source in fields)) continue;
    let v = fields[field.source];
    if (/int64_t/.test(field.type)) v = BigInt(v);
    msg[field.name] = v;
  }
  return msg;
}

// --- what alight sends ---
const counts = {};
const arrivals = {};  // msgid name -> [mono ns, ...]
const samples = {};   // msgid name -> last decoded fields
let echo = false;
let passive = false;  // with echo: answer nothing (the codec test reads every datagram)
let answeredTimesync = 0;
const commands = [];
const splitter = new mavlink.MavLinkPacketSplitter({}, { onCrcError: () => {} });
const parser = new mavlink.MavLinkPacketParser();
splitter.pipe(parser);
sock.on('message', (buf) => splitter.write(buf));
parser.on('data', (packet) => {
  const now = mono();
  const clazz = REGISTRY[packet.header.msgid];
  if (!clazz) return;
  const data = packet.protocol.data(packet.payload, clazz);
  const name = clazz.MSG_NAME;
  counts[name] = (counts[name] || 0) + 1;
  (arrivals[name] = arrivals[name] || []).push(now);
  samples[name] = toJson(data, clazz);
  if (echo) {
    out({ event: 'decoded', name, msgid: packet.header.msgid, seq: packet.header.seq,
          sysid: packet.header.sysid, compid: packet.header.compid,
          hex: packet.buffer.toString('hex'), fields: samples[name] });
  }
  if (silent || passive) return;
  if (name === 'TIMESYNC' && data.tc1 === 0n) {
    const reply = new BY_NAME.TIMESYNC();
    reply.tc1 = clockNs();
    reply.ts1 = data.ts1;
    reply.targetSystem = packet.header.sysid;
    reply.targetComponent = packet.header.compid;
    send(reply);
    ++answeredTimesync;
  } else if (name === 'COMMAND_LONG') {
    const f = toJson(data, REGISTRY[packet.header.msgid]);  // node-mavlink names them _param1...
    commands.push({ command: data.command, params: [f.param1, f.param2, f.param3, f.param4,
                                                    f.param5, f.param6, f.param7] });
    const ack = new BY_NAME.COMMAND_ACK();
    ack.command = data.command;
    ack.result = 0;  // MAV_RESULT_ACCEPTED
    ack.targetSystem = packet.header.sysid;
    ack.targetComponent = packet.header.compid;
    send(ack);
  }
});

// --- what it streams ---
let config = { heartbeat_hz: 2, odometry_hz: 50, radius: 2, omega: 0.8, down: -3 };
let timers = [];
function heartbeat() {
  if (silent) return;
  const hb = new BY_NAME.HEARTBEAT();
  hb.type = 2;        // MAV_TYPE_QUADROTOR
  hb.autopilot = 12;  // MAV_AUTOPILOT_PX4
  hb.baseMode = 128 | 1;  // armed, custom mode
  hb.systemStatus = 4;    // MAV_STATE_ACTIVE
  hb.mavlinkVersion = 3;
  send(hb);
  lastHeartbeatMono = mono();
  const es = new BY_NAME.EXTENDED_SYS_STATE();
  es.landedState = 2;  // MAV_LANDED_STATE_IN_AIR
  send(es);
  const mc = new BY_NAME.MISSION_CURRENT();
  mc.seq = 3;
  mc.total = 4;
  mc.missionState = 3;  // MISSION_STATE_ACTIVE
  send(mc);
}
// The circle, as test_mavlink_peer.cpp computes it: t in s of the autopilot's clock.
function odometry() {
  if (silent) return;
  const tNs = clockNs();
  const t = Number(tNs) / 1e9;
  const { radius: r, omega: w, down } = config;
  const o = new BY_NAME.ODOMETRY();
  o.timeUsec = tNs / 1000n;
  o.frameId = 1;        // MAV_FRAME_LOCAL_NED
  o.childFrameId = 12;  // MAV_FRAME_BODY_FRD
  o.x = r * Math.cos(w * t);
  o.y = r * Math.sin(w * t);
  o.z = down;
  const yaw = w * t + Math.PI / 2;  // heading along the circle, level
  o.q = [Math.cos(yaw / 2), 0, 0, Math.sin(yaw / 2)];
  o.vx = r * w;  // body FRD: forward along the circle
  o.vy = 0;
  o.vz = 0;
  o.rollspeed = 0;
  o.pitchspeed = 0;
  o.yawspeed = w;  // turning right (clockwise seen from above) at omega
  o.poseCovariance = new Array(21).fill(0);
  o.poseCovariance[0] = NaN;
  o.velocityCovariance = new Array(21).fill(0);
  o.velocityCovariance[0] = NaN;
  send(o);
}
function start() {
  for (const t of timers) clearInterval(t);
  timers = [];
  if (config.heartbeat_hz > 0) timers.push(setInterval(heartbeat, 1000 / config.heartbeat_hz));
  if (config.odometry_hz > 0) timers.push(setInterval(odometry, 1000 / config.odometry_hz));
  heartbeat();
}

function stats(name, fromS, windowS) {
  const a = arrivals[name] || [];
  const res = { event: 'stats', name, count: a.length, counts, answered_timesync: answeredTimesync,
                crc_errors: splitter.invalidPackages, unknown: splitter.unknownPackagesCount,
                valid: splitter.validPackages, commands, last: samples[name] || null,
                last_heartbeat_mono_ns: lastHeartbeatMono };
  if (a.length > 0) {
    const t0 = a[0] + BigInt(Math.round(fromS * 1e9));
    const t1 = t0 + BigInt(Math.round(windowS * 1e9));
    res.first_ns = a[0];
    res.last_ns = a[a.length - 1];
    res.in_window = a.filter((t) => t >= t0 && t < t1).length;
    res.window_complete = a[a.length - 1] >= t1;
    let gap = 0n;
    for (let i = 1; i < a.length; ++i) if (a[i] - a[i - 1] > gap) gap = a[i] - a[i - 1];
    res.max_gap_ns = gap;
  }
  return res;
}

const rl = readline.createInterface({ input: process.stdin });
rl.on('line', (line) => {
  let c;
  try {
    c = JSON.parse(line);
  } catch (e) {
    out({ event: 'error', what: 'bad json: ' + line });
    return;
  }
  switch (c.cmd) {
    case 'config':
      config = { ...config, ...c };
      silent = false;
      start();
      out({ event: 'configured' });
      break;
    case 'encode': {
      const clazz = BY_NAME[c.name];
      if (!clazz) {
        out({ event: 'error', what: 'unknown message ' + c.name });
        break;
      }
      const buf = new mavlink.MavLinkProtocolV2(c.sysid || 1, c.compid || 1).serialize(fromJson(c.fields, clazz), c.seq || 0);
      sock.send(buf, c.port, '127.0.0.1');
      out({ event: 'encoded', name: c.name, hex: buf.toString('hex') });
      break;
    }
    case 'echo':
      echo = !!c.on;
      passive = !!c.passive;
      out({ event: 'echoing', on: echo });
      break;
    case 'silence':
      silent = true;
      out({ event: 'silenced', last_heartbeat_mono_ns: lastHeartbeatMono });
      break;
    case 'stats':
      out(stats(c.name, c.from_s || 0, c.window_s || 10));
      break;
    case 'quit':
      for (const t of timers) clearInterval(t);
      sock.close();
      rl.close();
      break;
    default:
      out({ event: 'error', what: 'unknown command ' + c.cmd });
  }
});
rl.on('close', () => {
  for (const t of timers) clearInterval(t);
  try { sock.close(); } catch (e) {}
});

sock.bind(0, '127.0.0.1', () => {
  out({ event: 'ready', port: sock.address().port, boot_mono_ns: boot, node: process.version,
        node_mavlink: require(path.join(args.modules, 'node-mavlink', 'package.json')).version });
});
