#include "common/csv.hpp"

#include <algorithm>
#include <cerrno>
#include <cmath>
#include <cstdlib>
#include <fstream>
#include <sstream>

#include "common/error.hpp"

namespace duet::csv {

std::vector<std::string> split(std::string_view line) {
  std::vector<std::string> out;
  std::size_t start = 0;
  while (true) {
    const std::size_t comma = line.find(',', start);
    out.emplace_back(line.substr(start, comma == std::string_view::npos ? std::string_view::npos : comma - start));
    if (comma == std::string_view::npos) break;
    start = comma + 1;
  }
  return out;
}

Table Table::read(const std::filesystem::path& path, std::string_view what) {
  std::ifstream in(path, std::ios::binary);
  if (!in) throw Error(path.string() + ": cannot open the " + std::string(what));
  std::stringstream ss;
  ss << in.rdbuf();
  if (in.bad()) throw Error(path.string() + ": cannot read the " + std::string(what));
  return parse(ss.str(), path.string());
}

Table Table::parse(const std::string& text, const std::string& source) {
  Table t;
  t.m_source = source;
  std::size_t lineNo = 0, pos = 0;
  bool haveHeader = false;
  while (pos < text.size()) {
    std::size_t end = text.find('\n', pos);
    if (end == std::string::npos) end = text.size();
    std::string_view line(text.data() + pos, end - pos);
    pos = end + 1;
    ++lineNo;
    if (!line.empty() && line.back() == '\r') line.remove_suffix(1);
    if (line.empty()) continue;
    auto cells = split(line);
    if (!haveHeader) {
      t.m_header = std::move(cells);
      haveHeader = true;
      continue;
    }
    if (cells.size() != t.m_header.size())
      throw Error(source + ":" + std::to_string(lineNo) + ": " + std::to_string(cells.size()) + " columns, the header has " +
                  std::to_string(t.m_header.size()));
    t.m_rows.push_back(std::move(cells));
    t.m_lines.push_back(lineNo);
  }
  if (!haveHeader) throw Error(source + ": empty file (no header row)");
  return t;
}

std::size_t Table::column(std::string_view name, std::string_view hint) const {
  const auto it = std::find(m_header.begin(), m_header.end(), name);
  if (it == m_header.end())
    throw Error(m_source + ": no column '" + std::string(name) + "'" + (hint.empty() ? "" : " (" + std::string(hint) + ")"));
  return static_cast<std::size_t>(it - m_header.begin());
}

std::string Table::where(std::size_t row) const { return m_source + ":" + std::to_string(m_lines[row]); }

double Table::number(std::size_t row, std::size_t col) const {
  const std::string& c = m_rows[row][col];
  char* end = nullptr;
  errno = 0;
  const double v = std::strtod(c.c_str(), &end);
  if (c.empty() || end != c.c_str() + c.size() || errno == ERANGE || !std::isfinite(v))
    throw Error(where(row) + ": column '" + m_header[col] + "': '" + c + "' is not a finite number");
  return v;
}

long Table::integer(std::size_t row, std::size_t col) const {
  const std::string& c = m_rows[row][col];
  char* end = nullptr;
  errno = 0;
  const long v = std::strtol(c.c_str(), &end, 10);
  if (c.empty() || end != c.c_str() + c.size() || errno == ERANGE)
    throw Error(where(row) + ": column '" + m_header[col] + "': '" + c + "' is not an integer");
  return v;
}

}  // namespace duet::csv
