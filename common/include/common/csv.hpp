#pragma once
// The project's CSV files (traces, truths, note logs, alignments, pose files): a header row of
// column names, then rows of comma-separated cells. Read whole, with errors that name the file,
// the line and the column, so a hand-edited or truncated file says what is wrong with it.
// Blank lines are skipped and a trailing '\r' (a file saved on Windows) is dropped.
#include <cstddef>
#include <filesystem>
#include <string>
#include <string_view>
#include <vector>

namespace duet::csv {

class Table {
 public:
  // `what` names the file's role in messages ("trace", "note log", ...). Every row must have as
  // many cells as the header; a file with no header is an error.
  static Table read(const std::filesystem::path& path, std::string_view what);
  static Table parse(const std::string& text, const std::string& source);

  const std::vector<std::string>& header() const { return m_header; }
  std::size_t rows() const { return m_rows.size(); }

  // The index of a named column; throws naming the file, the column and `hint` (how to make a
  // file that has it) when it is missing.
  std::size_t column(std::string_view name, std::string_view hint = {}) const;

  const std::string& cell(std::size_t row, std::size_t col) const { return m_rows[row][col]; }
  // A finite number; throws "<file>:<line>: column '<name>': '<cell>' is not a number".
  double number(std::size_t row, std::size_t col) const;
  long integer(std::size_t row, std::size_t col) const;
  // "<file>:<line>" of a row, for the caller's own checks (times that go back, ...).
  std::string where(std::size_t row) const;

 private:
  std::string m_source;
  std::vector<std::string> m_header;
  std::vector<std::vector<std::string>> m_rows;
  std::vector<std::size_t> m_lines;  // the file line of each row
};

// Splits one line at commas (no quoting: the project's files hold names and numbers only).
std::vector<std::string> split(std::string_view line);

}  // namespace duet::csv
