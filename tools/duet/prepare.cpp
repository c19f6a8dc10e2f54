#include "duet/prepare.hpp"

#include <chrono>
#include <cmath>

#include "animator/motion/generator.hpp"
#include "animator/motion/pose.hpp"
#include "common/audio_file.hpp"
#include "common/error.hpp"
#include "common/version.hpp"
#include "duet/render.hpp"
#include "duet/room.hpp"
#include "plot/plot.hpp"

namespace duet::tools {
namespace fs = std::filesystem;

PrepareReport prepare(const PrepareOptions& opt, const std::function<void(const std::string&)>& progress) {
  PrepareReport rep;
  auto say = [&](const std::string& s) {
    if (progress) progress(s);
  };
  say("[1/5] reading " + opt.midi.string());
  const auto midiFile = midi::read(opt.midi);
  rep.roles = detectRoles(midiFile, opt.roles, &rep.warnings);
  if (opt.rehearsal && !fs::exists(*opt.rehearsal)) throw Error(opt.rehearsal->string() + ": rehearsal file not found");
  fs::create_directories(opt.out);
  if (!fs::is_directory(opt.out)) throw Error(opt.out.string() + ": cannot create the bundle folder");

  std::string trackList;
  for (int t : rep.roles.pianoTracks) {
    if (!trackList.empty()) trackList += ',';
    trackList += std::to_string(t);
  }
  say("[2/5] synthesizing the reference piano (tracks " + trackList + ")");
  RenderOptions ro;
  ro.tracks = rep.roles.pianoTracks;
  ro.soundfont = opt.soundfont;
  ro.sampleRate = 44100;
  ro.tailSeconds = 1.0;
  const auto rendered = renderMidi(midiFile, ro);
  const int rate = opt.features.sampleRate;
  const auto refMono = audio::resample(audio::mixToMono(rendered.audio), rendered.audio.sampleRate, rate);
  audio::write(opt.out / "reference-piano.wav", audio::Buffer{rate, 1, refMono});
  rep.referenceSeconds = double(refMono.size()) / rate;

  std::vector<float> rehMono;
  if (opt.rehearsal) {
    say("[3/5] reading the rehearsal " + opt.rehearsal->string());
    rehMono = audio::readMono(*opt.rehearsal, rate);
    if (rehMono.size() < static_cast<std::size_t>(rate)) throw Error(opt.rehearsal->string() + ": rehearsal is shorter than 1 s");
  } else {
    say("[3/5] no rehearsal given: the synthesized piano is the rehearsal");
    rehMono = refMono;
  }
  audio::write(opt.out / "rehearsal.wav", audio::Buffer{rate, 1, rehMono});
  rep.rehearsalSeconds = double(rehMono.size()) / rate;

  say("[4/5] computing features");
  tracker::FeatureExtractor fx(opt.features);
  bundle::FeatureMatrix feats;
  feats.cols = static_cast<std::size_t>(fx.dimensions());
  feats.hopSeconds = opt.features.hopSeconds();
  feats.data = fx.computeAll(rehMono, &feats.rows);
  bundle::writeFeatures(opt.out / "rehearsal.features", feats);

  const double hop = opt.features.hopSeconds();
  std::vector<std::pair<double, double>> points;
  if (opt.rehearsal) {
    say("[5/5] aligning rehearsal (" + std::to_string(int(rep.rehearsalSeconds)) + " s) to reference (" +
        std::to_string(int(rep.referenceSeconds)) + " s) by multiscale DTW" +
        (opt.alignment.transcriptionWeight >= 1  ? " over " + opt.alignment.transcription + "'s onsets"
         : opt.alignment.transcriptionWeight > 0 ? " over the features and " + opt.alignment.transcription + "'s onsets"
                                                 : " over the features") +
        (opt.alignment.anchorThreshold > 0 && opt.alignment.transcriptionWeight > 0 ? ", anchored at the onsets" : ""));
    const auto t0 = std::chrono::steady_clock::now();
    const auto path = tracker::alignRecordings(rehMono, refMono, opt.features, opt.alignment, opt.dtw);
    rep.alignSeconds = std::chrono::duration<double>(std::chrono::steady_clock::now() - t0).count();
    rep.dtwCells = path.cellsVisited;
    rep.meanCost = path.meanCost;
    // One point per rehearsal frame: the mean reference frame the path pairs it with.
    points = tracker::pathToPoints(path, hop, opt.features.centreSeconds());
  } else {
    say("[5/5] identity alignment (the rehearsal is the reference)");
    points = {{0.0, 0.0}, {rep.rehearsalSeconds, rep.rehearsalSeconds}};
  }
  bundle::Bundle::writeAlignment(opt.out / "alignment.csv", points);
  std::string violinFeatures;
  if (rep.roles.violinTrack >= 0 && std::isfinite(opt.violinReferenceDb)) {
    say("[violin] the rehearsal with the violin part at its timing, " + std::to_string(opt.violinReferenceDb) +
        " dB under the piano");
    const MonotoneMap rehToRef(points);
    RenderOptions vo;
    vo.tracks = {rep.roles.violinTrack};
    vo.soundfont = opt.soundfont;
    vo.sampleRate = 44100;
    vo.tailSeconds = 1.0;
    std::vector<std::pair<double, double>> beatToRehearsal;
    const double endBeat = midiFile.tempo.secondsToBeats(midiFile.durationSeconds) + 2;
    for (double b = 0; b <= endBeat; b += 1.0 / 32)
      beatToRehearsal.emplace_back(b, rehToRef.inverse(midiFile.tempo.beatsToSeconds(b)));
    vo.beatToSeconds = MonotoneMap(beatToRehearsal);
    const auto violin = audio::resample(audio::mixToMono(renderMidi(midiFile, vo).audio), vo.sampleRate, rate);
    if (gainUnder(rehMono, violin, opt.violinReferenceDb) > 0) {
      std::vector<float> mixed = rehMono;
      mixUnder(mixed, violin, opt.violinReferenceDb);
      tracker::FeatureExtractor fv(opt.features);
      bundle::FeatureMatrix withViolin;
      withViolin.cols = feats.cols;
      withViolin.hopSeconds = feats.hopSeconds;
      withViolin.data = fv.computeAll(mixed, &withViolin.rows);
      violinFeatures = "rehearsal-violin.features";
      bundle::writeFeatures(opt.out / violinFeatures, withViolin);
    }
  }
  if (violinFeatures.empty()) fs::remove(opt.out / "rehearsal-violin.features");  // a stale one
  {
    std::vector<double> r, t, diag, slope, slopeAt;
    for (const auto& [x, y] : points) {
      r.push_back(x);
      t.push_back(y);
      diag.push_back(x);
    }
    const MonotoneMap map(points);
    for (double x = 1.0; x + 1.0 < rep.rehearsalSeconds; x += 0.25) {
      slopeAt.push_back(x);
      slope.push_back((map(x + 1.0) - map(x - 1.0)) / 2.0);
    }
    plot::Figure fig(1000, 800, "Rehearsal to reference alignment");
    fig.panel("rehearsal (s)", "reference (s)").line(r, diag, plot::kLightGray, "identity").line(r, t, plot::kBlue, "DTW path");
    fig.panel("rehearsal (s)", "tempo ratio").line(slopeAt, slope, plot::kOrange, "d reference / d rehearsal (2 s)");
    fig.save(opt.out / "alignment.png");
  }
  fs::copy_file(opt.midi, opt.out / "reference.mid", fs::copy_options::overwrite_existing);

  bundle::Manifest m;
  m.title = opt.title.empty() ? opt.midi.stem().string() : opt.title;
  m.createdBy = std::string("duet ") + kVersion;
  m.rehearsalSource = opt.rehearsal ? opt.rehearsal->filename().string() : "synthesized";
  m.roles = rep.roles;
  m.featureConfig = tracker::toJson(opt.features);
  m.referenceSeconds = rep.referenceSeconds;
  m.rehearsalSeconds = rep.rehearsalSeconds;
  m.alignmentCost = rep.meanCost;
  if (opt.rehearsal) m.alignmentConfig = tracker::toJson(opt.alignment);
  m.violinFeatures = violinFeatures;
  m.violinLevelDb = opt.violinReferenceDb;
  if (opt.motion) {
    namespace mo = animator::motion;
    say("[motion] reading " + opt.motion->string() + ": normalise, 5-frame median");
    auto seq = mo::readPoseCsv(*opt.motion);
    mo::normalise(seq);
    mo::medianFilter(seq, 5);
    std::string source = opt.motion->filename().string();
    if (opt.motionAudio) {
      say("[motion] aligning " + opt.motionAudio->string() + " to the reference (all parts) by multiscale DTW");
      RenderOptions all;
      all.soundfont = opt.soundfont;
      all.sampleRate = 44100;
      all.tailSeconds = 1.0;
      const auto full = renderMidi(midiFile, all);
      const auto refAll = audio::resample(audio::mixToMono(full.audio), full.audio.sampleRate, rate);
      const auto take = audio::readMono(*opt.motionAudio, rate);
      if (take.size() < static_cast<std::size_t>(rate)) throw Error(opt.motionAudio->string() + ": the motion's audio is shorter than 1 s");
      const auto path = tracker::alignRecordings(take, refAll, opt.features, opt.alignment, opt.dtw);
      rep.motionAlignCost = path.meanCost;
      const MonotoneMap takeToRef(tracker::pathToPoints(path, hop, opt.features.centreSeconds()));
      // Resample onto the reference timeline: the pose at reference time tau is the take's pose
      // at the moment the take played tau.
      mo::PoseSequence onRef;
      const double end = std::min(rep.referenceSeconds, takeToRef(seq.times.back()));
      for (double tau = 0; tau <= end; tau += 1.0 / opt.motionFps) {
        onRef.times.push_back(tau);
        onRef.frames.push_back(seq.at(takeToRef.inverse(tau)));
      }
      seq = std::move(onRef);
      source += ", aligned to the reference through " + opt.motionAudio->filename().string() + " (DTW)";
    } else {
      source += " (on the reference timeline)";
    }
    mo::writePoseCsv(opt.out / "motion.csv", seq);
    rep.motionFrames = seq.size();
    m.motion = "motion.csv";
    m.motionSource = source;
  } else if (rep.roles.violinTrack >= 0) {
    namespace mo = animator::motion;
    const auto gen = mo::generateMotion(midiFile, rep.roles.violinTrack, opt.generator);
    say("[motion] generated from the violin part: " + std::to_string(gen.strokes.size()) + " bow strokes, " +
        std::to_string(gen.poses.size()) + " frames");
    mo::writePoseCsv(opt.out / "motion.csv", gen.poses);
    rep.motionFrames = gen.poses.size();
    m.motion = "motion.csv";
    m.motionSource = "generated from the score (duet motion)";
  }
  bundle::Bundle::writeManifest(opt.out, m);
  return rep;
}

}  // namespace duet::tools
