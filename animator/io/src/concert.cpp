#include "animator/io/concert.hpp"

#include <opencv2/core.hpp>
#include <opencv2/videoio.hpp>

#include <chrono>
#include <cmath>
#include <cstdlib>
#include <fstream>
#include <iostream>

#include "animator/motion/body.hpp"
#include "animator/render/renderer.hpp"
#include "animator/synth/performer.hpp"
#include "common/audio_file.hpp"
#include "common/csv.hpp"
#include "common/error.hpp"
#include "common/log.hpp"
#include "common/spsc_ring.hpp"
#include "common/status_line.hpp"

namespace animator::io {
namespace fs = std::filesystem;
using protocol::v1::Position;
using protocol::v1::TrackerState;

namespace {
std::vector<Position> readTrace(const fs::path& path) {
  const auto t = duet::csv::Table::read(path, "trace");
  const char* hint = "make it with duet-tracker --trace";
  const auto cl = t.column("live_s", hint), cr = t.column("reference_s", hint), ct = t.column("tempo", hint),
             cs = t.column("state", hint);
  std::vector<Position> out;
  for (std::size_t r = 0; r < t.rows(); ++r) {
    Position p;
    p.seq = out.size();
    std::copy_n("7472616365000000", 16, p.session.begin());  // "trace" in hex: one session
    p.liveS = t.number(r, cl);
    p.refS = t.number(r, cr);
    p.tempoRatio = t.number(r, ct);
    const std::string& s = t.cell(r, cs);
    p.state = s == "tracking" ? TrackerState::kTracking : s == "lost" ? TrackerState::kLost : TrackerState::kWaiting;
    out.push_back(p);
  }
  if (out.empty()) throw duet::Error(path.string() + ": the trace has no rows");
  return out;
}
}  // namespace

ConcertReport renderConcert(const ConcertOptions& opt, const duet::bundle::Bundle& bundle) {
  const auto t0 = std::chrono::steady_clock::now();
  ConcertReport rep;
  const auto packets = readTrace(opt.trace);
  const auto& m = bundle.manifest();
  const auto midi = duet::midi::read(bundle.file(m.midi));
  std::optional<motion::PoseSequence> poses;
  if (!m.motion.empty()) poses = motion::readPoseCsv(bundle.file(m.motion));
  const auto avatar = opt.avatar ? avatar::loadGltf(*opt.avatar, opt.boneMap) : avatar::makeDefaultAvatar();
  const double end = packets.back().liveS + opt.tailSeconds;
  rep.seconds = end;

  // Audio: the violin as the live animator would have played it, on the live timeline.
  const fs::path wav = fs::path(opt.videoOut).replace_extension(".audio.wav");
  {
    synth::Synth synth(opt.synth, opt.soundfont);
    std::vector<int> parts;
    if (m.roles.violinTrack >= 0) parts.push_back(m.roles.violinTrack);
    synth::Performer perf(opt.follower, opt.player, ScorePlayer::eventsOf(midi, parts), synth);
    duet::SpscRing<synth::SoundedNote> sounded(1 << 12);
    perf.setNoteLog(&sounded);
    std::ofstream notesCsv;
    if (opt.notesOut) {
      notesCsv.open(*opt.notesOut);
      if (!notesCsv) throw duet::Error(opt.notesOut->string() + ": cannot write the note log");
      notesCsv << "live_s,ref_s,channel,key,velocity\n";
    }
    const int sr = opt.synth.sampleRate, block = 64;
    std::vector<float> piano;
    if (opt.piano) piano = duet::audio::readMono(*opt.piano, sr);
    duet::audio::StreamWriter out(wav, sr, 2);
    std::vector<float> buf(2 * block), pair(2 * block);
    std::size_t next = 0;
    const auto total = static_cast<std::size_t>(end * sr);
    bool stopped = false;
    for (std::size_t pos = 0; pos < total; pos += block) {
      const double t = double(pos) / sr;
      while (next < packets.size() && packets[next].liveS <= t) perf.onPacket(packets[next++]);
      // The trace has ended: release everything once, then only the tails ring (as the live
      // animator does when it stops), so nothing starts in the tail.
      if (!stopped && next == packets.size() && t > packets.back().liveS + 0.05) {
        perf.stop();
        stopped = true;
      }
      if (stopped) synth.render(buf.data(), block);
      else perf.renderBlock(t, buf.data(), block);
      for (int i = 0; i < block; ++i) {
        const float v = 0.5f * (buf[2 * i] + buf[2 * i + 1]);
        const std::size_t k = pos + static_cast<std::size_t>(i);
        pair[2 * i] = opt.piano ? (k < piano.size() ? piano[k] : 0.0f) : buf[2 * i];
        pair[2 * i + 1] = opt.piano ? v : buf[2 * i + 1];
      }
      out.writeFrames(pair.data(), block);
      synth::SoundedNote n;
      while (sounded.pop(&n, 1) == 1)
        if (notesCsv.is_open())
          notesCsv << n.liveS << "," << n.refS << "," << int(n.channel) << "," << int(n.key) << "," << int(n.velocity) << "\n";
    }
    rep.notes = perf.player().notesStarted();
  }

  // Video: the follower again (the same packets, so the same places), the pose there, IK, the
  // instruments, a frame.
  render::RendererConfig rc;
  rc.width = opt.width;
  rc.height = opt.height;
  rc.stage = opt.stage;
  render::Renderer renderer(rc, avatar);
  const auto director = render::CameraDirector::forPiece(opt.stage, midi, m.roles.violinTrack);
  rep.renderer = renderer.glRenderer();
  const fs::path silent = fs::path(opt.videoOut).replace_extension(".video.mp4");
  cv::VideoWriter video(silent.string(), cv::VideoWriter::fourcc('a', 'v', 'c', '1'), opt.fps, cv::Size(opt.width, opt.height));
  if (!video.isOpened()) throw duet::Error(silent.string() + ": OpenCV cannot write H.264 video here");
  PositionFollower follower(opt.follower);
  motion::BodyConfig bodyCfg;
  bodyCfg.hands = opt.hands;
  auto body = motion::Body::forPiece(avatar.rig, midi, m.roles.violinTrack, std::move(poses), bodyCfg);
  std::vector<std::uint8_t> rgb;
  cv::Mat frame(opt.height, opt.width, CV_8UC3);
  std::size_t next = 0;
  const auto frames = static_cast<std::size_t>(std::ceil(end * opt.fps));
  duet::Progress progress("rendering the concert video");
  double refS = 0;
  motion::PoseSequence shown;
  for (std::size_t k = 0; k < frames; ++k) {
    const double t = double(k) / opt.fps;
    while (next < packets.size() && packets[next].liveS <= t) follower.onPacket(packets[next++]);
    const auto o = follower.at(t);
    if (o.playing || o.jumped) refS = o.refS;
    const auto& bf = body.at(refS);
    if (opt.motionOut) {
      shown.times.push_back(t);
      shown.frames.push_back(bf.source);
    }
    renderer.setCamera(director.at(refS));
    renderer.draw(*bf.pose, bf.instruments);
    renderer.readPixels(rgb);
    // RGB -> OpenCV's BGR, straight through the (continuous) frame buffer.
    std::uint8_t* d = frame.ptr<std::uint8_t>(0);
    for (std::size_t i = 0; i < rgb.size(); i += 3) {
      d[i] = rgb[i + 2];
      d[i + 1] = rgb[i + 1];
      d[i + 2] = rgb[i];
    }
    video.write(frame);
    ++rep.frames;
    progress.update(double(k + 1) / double(frames));
  }
  video.release();
  if (opt.motionOut) motion::writePoseCsv(*opt.motionOut, shown);
  // Mux: the video stream as is, the audio as AAC.
  auto quote = [](const fs::path& p) {  // for the shell: '...' with every ' spelled '\''
    std::string q = "'";
    for (char c : p.string()) q += c == '\'' ? std::string("'\\''") : std::string(1, c);
    return q + "'";
  };
  const std::string cmd = "ffmpeg -y -loglevel error -i " + quote(silent) + " -i " + quote(wav) +
                          " -c:v copy -c:a aac -b:a 192k -shortest " + quote(opt.videoOut);
  if (std::system("command -v ffmpeg >/dev/null 2>&1") == 0 && std::system(cmd.c_str()) == 0) {
    rep.muxed = true;
    fs::remove(silent);
    fs::remove(wav);
  } else {
    duet::log::warn("ffmpeg is not available or failed: the video is " + silent.string() + ", its audio " +
                    wav.string() + " (apt-get install ffmpeg to mux them)");
  }
  rep.wallSeconds = std::chrono::duration<double>(std::chrono::steady_clock::now() - t0).count();
  return rep;
}

}  // namespace animator::io
