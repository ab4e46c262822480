/*
 * ctlclient.h - the client side of the daemon's control socket.
 *
 * ctlclient connects to the daemon's UNIX socket, sends one request line
 * (ctlproto.h: {"v":1,"cmd":...} with string and number fields), and reads
 * reply lines back; ctlclient_field picks one value out of a reply line
 * the daemon wrote. It prints nothing but its errors, and knows no command
 * (cli_session.h does). Not thread-safe: one connection, one thread.
 */
#ifndef IMPACTD_CTLCLIENT_H
#define IMPACTD_CTLCLIENT_H

#include <stdbool.h>
#include <stddef.h>

struct ctlclient;

/* One field of a request: a string, or when str is NULL a whole number (boolean: true/false). */
struct ctlclient_field {
	const char *key;
	const char *str;
	long num;
	int boolean;			/* num as true (non-zero) or false */
};

/*
 * Connect to the daemon at path. Returns 0, -ENAMETOOLONG or the connect
 * error (logged, naming the path); *out untouched on error.
 */
int ctlclient_open(struct ctlclient **out, const char *path);
/* NULL is a no-op. */
void ctlclient_close(struct ctlclient *c);
/*
 * Send {"v":CTL_VERSION,"cmd":cmd, fields...} as one line. Returns 0,
 * -E2BIG (logged) when it is longer than the daemon takes, or -EPIPE.
 */
int ctlclient_send(struct ctlclient *c, const char *cmd, const struct ctlclient_field *f, size_t n);
/* The next reply line into buf [size: len], newline removed. 0, or -EPIPE at the end. */
int ctlclient_read(struct ctlclient *c, char *buf, size_t len);
/* Does the reply line say "ok":true? */
bool ctlclient_ok(const char *line);
/*
 * The value of "key" in a reply line of the daemon's (which names each key
 * once): a string unquoted (simple escapes only), or the bare token
 * (number, true, false, null), into out [size: len]; "" when absent.
 * Returns out.
 */
const char *ctlclient_field(const char *line, const char *key, char *out, size_t len);

#endif
