// Structured, journald-friendly logging for handoff-runtime: one line per record on
// stderr, written with a single write(2) so lines never interleave, as
//   <P>[runtime] message key=value key="value with spaces"
// where <P> is the syslog priority (3 err, 4 warning, 5 notice, 6 info, 7 debug) that
// journald turns into the record's PRIORITY (SyslogLevelPrefix=yes, its default).
// The level is an atomic: a SIGHUP reload of `log.level` changes it between ticks.
#pragma once

#include <string>

namespace handoff::service {

enum class Level : int { kErr = 3, kWarning = 4, kNotice = 5, kInfo = 6, kDebug = 7 };

const char* level_name(Level level);                  // "err", "warning", ...
bool parse_level(const std::string& text, Level* out);  // the names above (and "error", "warn")

void set_level(Level level);
Level level();
inline bool enabled(Level l) { return static_cast<int>(l) <= static_cast<int>(level()); }

// printf-style; the message is free text followed by key=value fields.
void logf(Level level, const char* format, ...) __attribute__((format(printf, 2, 3)));

// `value` quoted when it holds spaces, quotes or '=' (for key=value fields).
std::string quoted(const std::string& value);

}  // namespace handoff::service

#define HLOG_ERR(...) ::handoff::service::logf(::handoff::service::Level::kErr, __VA_ARGS__)
#define HLOG_WARN(...) ::handoff::service::logf(::handoff::service::Level::kWarning, __VA_ARGS__)
#define HLOG_NOTICE(...) ::handoff::service::logf(::handoff::service::Level::kNotice, __VA_ARGS__)
#define HLOG_INFO(...) ::handoff::service::logf(::handoff::service::Level::kInfo, __VA_ARGS__)
#define HLOG_DEBUG(...) ::handoff::service::logf(::handoff::service::Level::kDebug, __VA_ARGS__)
