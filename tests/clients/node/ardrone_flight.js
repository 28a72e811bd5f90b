// One flight with node-ar-drone (felixge/ar-drone on npm), as its users write them:
// take off at once (the take-off bit from the first REF on), fly forward, read the
// navdata and the video with the library's own parsers, land. The emulator's test
// reads what happens from the JSON lines printed on stdout.
//
// usage: node ardrone_flight.js HOST NAVDATA_PORT VIDEO_PORT AT_PORT MODE
//   MODE flight: take off, forward for 1.5 s, land, exit
//   MODE hover:  take off, then hover until killed (a client that dies in flight)
'use strict';

const arDrone = require('ar-drone');
const PaVEParser = require('ar-drone/lib/video/PaVEParser');
const TcpVideoStream = require('ar-drone/lib/video/TcpVideoStream');

const [host, navdataPort, videoPort, atPort, mode] = process.argv.slice(2);
const ip = host;

function say(event, fields) {
  process.stdout.write(JSON.stringify(Object.assign({ event: event }, fields || {})) + '\n');
}

const client = new arDrone.Client({
  ip: ip,
  udpControl: new arDrone.UdpControl({ ip: ip, port: Number(atPort) }),
  udpNavdataStream: new arDrone.UdpNavdataStream({ ip: ip, port: Number(navdataPort) }),
});
client.resume();

// node-ar-drone asks for demo navdata once, in resume(): started before the drone,
// it gets the headers of bootstrap navdata only (as from a real drone just booted),
// so flight is also told from the state bits of the header.
let navdataCount = 0;
let lastDemo = null;
let flyingBit = 0;
client.on('navdata', function (navdata) {
  navdataCount += 1;
  if (navdata.demo) {
    lastDemo = navdata.demo;
  }
  if (navdata.droneState) {
    flyingBit = navdata.droneState.flying;
  }
});

// The video, parsed by the library's PaVE parser (frames of H.264).
let frames = 0;
let keyframes = 0;
let frameSize = null;
const video = new TcpVideoStream({ ip: ip, port: Number(videoPort), timeout: 5000 });
const parser = new PaVEParser();
parser.on('data', function (frame) {
  frames += 1;
  if (frame.frame_type === 1) {
    keyframes += 1;
  }
  frameSize = [frame.display_width, frame.display_height];
});
function connectVideo() {
  video.connect(function (err) {
    if (err) {
      setTimeout(connectVideo, 500); // the drone may not be up yet
    }
  });
}
video.on('data', function (buffer) {
  parser.write(buffer);
});
video.on('error', function () {});
connectVideo();

function summary() {
  return {
    navdata: navdataCount,
    demo: lastDemo !== null,
    flying_bit: flyingBit,
    state: lastDemo ? lastDemo.controlState : null,
    altitude_m: lastDemo ? lastDemo.altitudeMeters : null,
    battery_pct: lastDemo ? lastDemo.batteryPercentage : null,
    frames: frames,
    keyframes: keyframes,
    frame_size: frameSize,
  };
}

function finish(code) {
  say('exit', summary());
  video.end();
  process.exit(code);
}

setTimeout(function () {
  say('timeout', summary());
  finish(1);
}, 60000);

// Airborne: the library's 'hovering' event, or the flying bit held for 3 s.
let airborne = false;
let flyingSince = null;
function onAirborne(how) {
  if (airborne) {
    return;
  }
  airborne = true;
  say('airborne', Object.assign({ how: how }, summary()));
  fly();
}
setInterval(function () {
  if (!flyingBit) {
    flyingSince = null;
  } else if (flyingSince === null) {
    flyingSince = Date.now();
  } else if (Date.now() - flyingSince > 3000) {
    onAirborne('flying bit');
  }
}, 100);

say('started');
client.takeoff(function () {
  onAirborne('hovering event');
});

function fly() {
  if (mode === 'hover') {
    return; // until killed
  }
  const forwardMs = mode === 'flight' ? 1500 : 0;
  if (forwardMs > 0) {
    client.front(0.3);
  }
  setTimeout(function () {
    client.stop();
    say('forward_done', summary());
    let landed = false;
    function onLanded() {
      if (landed) {
        return;
      }
      landed = true;
      say('landed', summary());
      setTimeout(function () {
        finish(0);
      }, 300);
    }
    client.land(onLanded);
    const watch = setInterval(function () {
      if (lastDemo === null && !flyingBit) {
        clearInterval(watch);
        onLanded();
      }
    }, 100);
  }, forwardMs);
}
