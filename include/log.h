/*
 * log.h - leveled logging to stderr.
 *
 * One line per message, prefixed with the program name and, under systemd
 * (JOURNAL_STREAM set), a syslog-style <N> level that journald understands. It
 * does not format results for users (that is report.c) and is never called
 * from the DSP modules, which return error codes instead.
 *
 * Invariant: a message is written with a single write(2), so lines from the
 * acquisition and processing threads never interleave; a control character
 * in a message (a newline in a wheel id, an escape) is written as '?', so
 * no text can forge a line of the log.
 *
 * Each thread also keeps the last error or warning it logged
 * (log_last_error), so a daemon can hand the very message to the client
 * whose request failed, or who watches a device that was lost.
 *
 * Threads: any thread may log; a signal handler may not (it only sets a
 * flag).
 */
#ifndef IMPACTD_LOG_H
#define IMPACTD_LOG_H

enum log_level { LOG_LVL_ERR = 3, LOG_LVL_WARN = 4, LOG_LVL_INFO = 6, LOG_LVL_DEBUG = 7 };

#define LOG_ERROR_MAX 512	/* bytes of the last error kept per thread */

/* Set the program name used as prefix (borrowed; must outlive logging). */
void log_init(const char *progname);
/* Messages above this level are dropped. Default LOG_LVL_INFO. */
void log_set_level(enum log_level lvl);
/* printf-style; a trailing newline is added. */
void log_err(const char *fmt, ...) __attribute__((format(printf, 1, 2)));
void log_warn(const char *fmt, ...) __attribute__((format(printf, 1, 2)));
void log_info(const char *fmt, ...) __attribute__((format(printf, 1, 2)));
void log_debug(const char *fmt, ...) __attribute__((format(printf, 1, 2)));
/* Forget this thread's last error. */
void log_clear_error(void);
/* This thread's last error or warning since log_clear_error, without prefix; "" if none. */
const char *log_last_error(void);

#endif
