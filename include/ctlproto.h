/*
 * ctlproto.h - the control socket's protocol: one JSON object per line.
 *
 * A request is a flat JSON object on one line of at most CTL_MAX_LINE
 * bytes: {"v": 1, "cmd": "start", "wheel": "W-17", "averages": 10}. Keys
 * are strings; values are strings, numbers, true, false or null; nesting is
 * refused. ctlproto parses a request into a struct and checks it (the
 * version, a known command, the types of the fields it uses); it does not
 * act on it, and it never allocates.
 *
 * Invariant: every input, of any bytes and length, yields either a request
 * or a specific error with a message for the reply; the parser never reads
 * past the length given.
 */
#ifndef IMPACTD_CTLPROTO_H
#define IMPACTD_CTLPROTO_H

#include <stddef.h>

#define CTL_VERSION 1
#define CTL_MAX_LINE 4096		/* bytes of one request, newline excluded */
#define CTL_MAX_TEXT 256		/* bytes of one string value */

enum ctl_cmd {
	CTL_STATUS, CTL_START, CTL_STOP, CTL_ABORT, CTL_WATCH, CTL_ACCEPT_LAST, CTL_REJECT_LAST,
	CTL_ACCEPT, CTL_REJECT, CTL_HIT, CTL_LEVEL,
};

struct ctl_request {
	int version;
	enum ctl_cmd cmd;
	char wheel[CTL_MAX_TEXT];	/* start: required */
	char operator_[CTL_MAX_TEXT];	/* start: optional */
	char notes[CTL_MAX_TEXT];	/* start: optional */
	int averages;			/* start: 0 = the configuration's */
	int index;			/* accept, reject, hit: required, the hit's, 1-based */
	int force;			/* stop: store the session even without an accepted hit */
	/*
	 * start: the session's own settings, as text ("" = the configuration's):
	 * trigger.channel, trigger.level, trigger.pretrigger, analysis.window,
	 * analysis.block, in that order (CTL_SETTINGS). A number may come as a
	 * JSON number or a string.
	 */
	char setting[5][64];
};

#define CTL_SETTINGS 5
/* The JSON key of start's setting i, and the configuration key it sets. */
extern const char *const ctl_setting_key[CTL_SETTINGS], *const ctl_setting_cfg[CTL_SETTINGS];

/*
 * Parse line [size: len] (no newline). req: output. Returns 0, or -EINVAL
 * with err [size: errlen] saying what is wrong ("not JSON at byte 12",
 * "unknown command 'frob'", "start needs a wheel", ...), or -E2BIG when
 * len exceeds CTL_MAX_LINE.
 */
int ctl_parse(const char *line, size_t len, struct ctl_request *req, char *err, size_t errlen);

/* The name of a command ("status", "start", ...). */
const char *ctl_cmd_name(enum ctl_cmd cmd);

#endif
