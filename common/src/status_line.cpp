#include "common/status_line.hpp"

#include <unistd.h>

#include <algorithm>
#include <cmath>

#include "common/log.hpp"

namespace duet {

StatusLine::StatusLine(bool enabled, double plainPeriodS)
    : StatusLine(!enabled ? Mode::kOff : ::isatty(STDERR_FILENO) ? Mode::kTerminal : Mode::kPlain, plainPeriodS,
                 stderr) {}

StatusLine::StatusLine(Mode mode, double plainPeriodS, std::FILE* out) : m_mode(mode), m_period(plainPeriodS), m_out(out) {}

StatusLine::~StatusLine() { finish(); }

void StatusLine::update(const std::string& text) {
  if (m_mode == Mode::kOff) return;
  const auto now = std::chrono::steady_clock::now();
  const double since = std::chrono::duration<double>(now - m_last).count();
  if (m_any && since < (m_mode == Mode::kTerminal ? 0.25 : m_period)) return;
  force(text);
}

void StatusLine::force(const std::string& text) {
  if (m_mode == Mode::kOff) return;
  m_last = std::chrono::steady_clock::now();
  m_any = true;
  if (m_mode == Mode::kTerminal) duet::log::status(text, m_out);
  else duet::log::plain(text, m_out);
}

void StatusLine::finish() {
  if (m_mode == Mode::kTerminal && m_any) duet::log::endStatus(m_out);
  m_any = false;
}

Progress::Progress(std::string what, bool enabled)
    : Progress(std::move(what), !enabled ? StatusLine::Mode::kOff
                                         : ::isatty(STDERR_FILENO) ? StatusLine::Mode::kTerminal : StatusLine::Mode::kPlain,
               stderr) {}

Progress::Progress(std::string what, StatusLine::Mode mode, std::FILE* out) : m_what(std::move(what)), m_line(mode, 0.0, out) {}

void Progress::update(double fraction) {
  const int percent = static_cast<int>(std::lround(std::clamp(fraction, 0.0, 1.0) * 100));
  const std::string text = m_what + " " + std::to_string(percent) + "%";
  if (m_line.mode() == StatusLine::Mode::kPlain) {
    const int quarter = percent / 25;
    if (quarter == m_lastQuarter) return;
    m_lastQuarter = quarter;
  }
  if (percent >= 100) m_line.force(text);
  else m_line.update(text);
  if (percent >= 100) m_line.finish();
}

}  // namespace duet
