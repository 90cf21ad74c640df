// node-ar-drone's own video client (npm `ar-drone` 0.3.3: TcpVideoStream and PaVEParser, MIT)
// reading our AR.Drone emulator's video: usage `node ardrone_video.mjs PORT FRAMES`. Prints one
// JSON line: the frames' headers as node-ar-drone parsed them, and what their payloads hold
// (Annex B start codes, NAL unit types). Exits non-zero on any parser error or timeout.
import { createRequire } from "node:module";

const require = createRequire(import.meta.url);
const TcpVideoStream = require("ar-drone/lib/video/TcpVideoStream");
const PaVEParser = require("ar-drone/lib/video/PaVEParser");

const [port, wanted] = [Number(process.argv[2]), Number(process.argv[3] ?? 30)];
const stream = new TcpVideoStream({ ip: "127.0.0.1", port, timeout: 5000 });
const parser = new PaVEParser();
const frames = [];

function nalTypes(payload) {
  const types = [];
  for (let i = 0; i + 3 < payload.length; i++) {
    if (payload[i] === 0 && payload[i + 1] === 0 && payload[i + 2] === 1) {
      types.push(payload[i + 3] & 0x1f);
      i += 2;
    }
  }
  return types;
}

const timer = setTimeout(() => {
  console.error(`timed out with ${frames.length} of ${wanted} frames`);
  process.exit(3);
}, 30000);

parser.on("error", (err) => {
  console.error(`PaVEParser: ${err.message}`);
  process.exit(2);
});
parser.on("data", (frame) => {
  frames.push({
    signature: frame.signature,
    codec: frame.video_codec,
    header_size: frame.header_size,
    coded: [frame.encoded_stream_width, frame.encoded_stream_height],
    display: [frame.display_width, frame.display_height],
    number: frame.frame_number,
    timestamp_ms: frame.timestamp,
    frame_type: frame.frame_type,
    payload_size: frame.payload_size,
    payload_bytes: frame.payload.length,
    nal_types: [...new Set(nalTypes(frame.payload))],
  });
  if (frames.length >= wanted) {
    clearTimeout(timer);
    console.log(JSON.stringify({ frames }));
    stream.end();
    process.exit(0);
  }
});
stream.on("error", (err) => {
  console.error(`TcpVideoStream: ${err.message}`);
  process.exit(2);
});
stream.on("data", (buffer) => parser.write(buffer));
stream.connect((err) => {
  if (err) {
    console.error(`connecting to 127.0.0.1:${port}: ${err.message}`);
    process.exit(2);
  }
});
