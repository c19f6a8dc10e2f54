#include "tracker/tracker.hpp"

#include <algorithm>
#include <cmath>

#include "common/error.hpp"

namespace tracker {

void readConfig(duet::config::Reader& r, TrackerConfig& c) {
  auto o = r.child("odtw");
  readConfig(o, c.odtw);
  r.integer("gateFrames", c.gateFrames, 1, 500);
  r.number("tempoWindowSeconds", c.tempoWindowSeconds, 0.2, 30);
  r.number("lostCost", c.lostCost, 0, 1, true);
  r.number("mapSlopeSeconds", c.mapSlopeSeconds, 0.02, 30);
  r.finish();
}

nlohmann::json toJson(const TrackerConfig& c) {
  return {{"odtw", {{"backSeconds", c.odtw.backSeconds}, {"aheadSeconds", c.odtw.aheadSeconds}}},
          {"gateFrames", c.gateFrames},
          {"tempoWindowSeconds", c.tempoWindowSeconds},
          {"lostCost", c.lostCost},
          {"mapSlopeSeconds", c.mapSlopeSeconds}};
}

const char* toString(State s) {
  switch (s) {
    case State::kWaiting: return "waiting";
    case State::kTracking: return "tracking";
    case State::kLost: return "lost";
  }
  return "?";
}

Piece Piece::load(const duet::bundle::Bundle& b) {
  Piece p;
  const auto& m = b.manifest();
  duet::config::Errors errors;
  duet::config::Reader r(&m.featureConfig, "features", errors.sink());
  readConfig(r, p.features);
  errors.throwIfErrors(b.file("manifest.json").string());
  p.rehearsal = duet::bundle::readFeatures(b.file(m.features));
  FeatureExtractor probe(p.features);
  if (static_cast<int>(p.rehearsal.cols) != probe.dimensions())
    throw duet::Error(b.file(m.features).string() + ": has " + std::to_string(p.rehearsal.cols) +
                      " dimensions but the manifest's feature config gives " + std::to_string(probe.dimensions()));
  if (p.rehearsal.rows < 10) throw duet::Error(b.file(m.features).string() + ": rehearsal is too short to track");
  p.rehearsalToReference = b.rehearsalToReference();
  p.tempo = duet::midi::read(b.file(m.midi)).tempo;
  return p;
}

Tracker::Tracker(const TrackerConfig& cfg, const Piece& piece)
    : m_cfg(cfg),
      m_piece(piece),
      m_features(piece.features),
      m_odtw(cfg.odtw, piece.rehearsal.data.data(), piece.rehearsal.rows,
             static_cast<int>(piece.rehearsal.cols), piece.features.hopSeconds()) {
  m_frame.resize(static_cast<std::size_t>(m_features.dimensions()));
  // The first rehearsal frame whose spectrum part is not pure silence.
  const int bins = m_features.bins();
  for (std::size_t j = 0; j < piece.rehearsal.rows; ++j) {
    if (piece.rehearsal.row(j)[bins] < 0.99f * std::sqrt(1.0f - static_cast<float>(piece.features.onsetWeight))) {
      m_startFrame = j;
      break;
    }
  }
  const auto hist = static_cast<std::size_t>(std::ceil(cfg.tempoWindowSeconds / piece.features.hopSeconds())) + 1;
  m_histT.assign(hist, 0.0);
  m_histR.assign(hist, 0.0);
  m_est.refS = piece.rehearsalToReference(0.0);
}

void Tracker::updateTempo() noexcept {
  m_histT[m_histHead] = m_est.liveS;
  m_histR[m_histHead] = m_est.rehearsalS;
  m_histHead = (m_histHead + 1) % m_histT.size();
  m_histCount = std::min(m_histCount + 1, m_histT.size());
  if (m_histCount < 10) return;
  double st = 0, sr = 0;
  for (std::size_t i = 0; i < m_histCount; ++i) { st += m_histT[i]; sr += m_histR[i]; }
  const double mt = st / m_histCount, mr = sr / m_histCount;
  double stt = 0, str = 0;
  for (std::size_t i = 0; i < m_histCount; ++i) {
    stt += (m_histT[i] - mt) * (m_histT[i] - mt);
    str += (m_histT[i] - mt) * (m_histR[i] - mr);
  }
  if (stt > 0) m_rehearsalTempo = std::clamp(str / stt, 0.25, 4.0);
}

const Estimate& Tracker::process(const float* hop) noexcept {
  const double hopS = m_piece.features.hopSeconds();
  m_est.levelDb = m_features.process(hop, m_frame.data());
  ++m_est.frame;
  m_est.liveS = m_est.frame * hopS;
  if (!m_odtw.started()) {
    m_loudRun = m_est.levelDb >= m_piece.features.silenceDb ? m_loudRun + 1 : 0;
    if (m_loudRun < m_cfg.gateFrames) return m_est;  // still waiting
    m_odtw.start(m_frame.data(), m_startFrame);
  } else {
    m_odtw.step(m_frame.data());
  }
  m_est.rehearsalS = (m_odtw.position() + 1) * hopS;  // frame j ends at (j + 1) hops
  m_est.cost = m_odtw.normalizedCost();
  updateTempo();
  const auto& map = m_piece.rehearsalToReference;
  m_est.refS = std::max(0.0, map(m_est.rehearsalS));
  m_est.refBeats = std::max(0.0, m_piece.tempo.secondsToBeats(m_est.refS));
  const double h = m_cfg.mapSlopeSeconds;
  const double r0 = std::max(0.0, m_est.rehearsalS - h);
  const double mapSlope = (map(r0 + 2 * h) - map(r0)) / (2 * h);
  m_est.tempoRatio = std::clamp(m_rehearsalTempo * mapSlope, 0.0, 16.0);
  m_est.tempoBpm = std::clamp(m_est.tempoRatio * m_piece.tempo.bpmAtSeconds(m_est.refS), 0.0, 2000.0);
  m_est.confidence = std::clamp(1.0 - m_est.cost / m_cfg.lostCost, 0.0, 1.0);
  m_est.state = m_est.cost > m_cfg.lostCost ? State::kLost : State::kTracking;
  return m_est;
}

}  // namespace tracker
