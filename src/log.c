/*
 * log.c - leveled logging to stderr (see log.h).
 */
#include "log.h"
#include "text.h"

#include <stdarg.h>
#include <stdio.h>
#include <stdlib.h>
#include <string.h>
#include <unistd.h>

static const char *log_prog = "impactd";
static enum log_level log_max = LOG_LVL_INFO;
static _Thread_local char last_error[LOG_ERROR_MAX];	/* this thread's last error or warning */

void log_init(const char *progname)
{
	if (progname != NULL)
		log_prog = progname;
}

void log_set_level(enum log_level lvl)
{
	log_max = lvl;
}

static void log_emit(enum log_level lvl, const char *fmt, va_list ap)
{
	char line[1024];
	int n = 0;

	if (lvl > log_max)
		return;
	if (getenv("JOURNAL_STREAM") != NULL)	/* stderr goes to journald */
		n = snprintf(line, sizeof(line), "<%d>", (int)lvl);
	n += snprintf(line + n, sizeof(line) - (size_t)n, "%s: %s", log_prog,
		      lvl == LOG_LVL_ERR ? "error: " : lvl == LOG_LVL_WARN ? "warning: " : "");
	if (n < (int)sizeof(line) - 1) {
		int start = n;

		n += vsnprintf(line + n, sizeof(line) - (size_t)n, fmt, ap);
		if (lvl <= LOG_LVL_WARN) {
			snprintf(last_error, sizeof(last_error), "%s", line + start);
			text_scrub(last_error, strlen(last_error));
		}
	}
	if (n > (int)sizeof(line) - 2)
		n = (int)sizeof(line) - 2;
	text_scrub(line, (size_t)n);	/* one message, one line: nothing can forge another */
	line[n++] = '\n';
	if (write(STDERR_FILENO, line, (size_t)n) < 0)
		return;	/* nowhere left to report it */
}

void log_clear_error(void)
{
	last_error[0] = '\0';
}

const char *log_last_error(void)
{
	return last_error;
}

#define LOG_FN(name, lvl)                          \
	void name(const char *fmt, ...)            \
	{                                          \
		va_list ap;                        \
		va_start(ap, fmt);                 \
		log_emit(lvl, fmt, ap);            \
		va_end(ap);                        \
	}
LOG_FN(log_err, LOG_LVL_ERR)
LOG_FN(log_warn, LOG_LVL_WARN)
LOG_FN(log_info, LOG_LVL_INFO)
LOG_FN(log_debug, LOG_LVL_DEBUG)
