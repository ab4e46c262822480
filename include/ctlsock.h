/*
 * ctlsock.h - the daemon's control socket: a UNIX stream socket that
 * speaks ctlproto (one JSON request per line, one JSON reply per line).
 *
 * ctlsock owns the socket file (mode 0660, optionally a group), accepts up
 * to CTLSOCK_MAX_CLIENTS clients, cuts their bytes into lines, parses each
 * with ctl_parse and hands a valid request to the caller's handler. It
 * answers malformed, oversized and surplus requests itself, with
 * {"v":1,"ok":false,"error":"..."}. It does not know what a command does;
 * that is the handler's, which writes the reply object.
 *
 * Slow or idle clients cannot lock others out: one that is not watching
 * and sends no complete line for CTLSOCK_LINE_MS is dropped, and when every
 * slot is taken a new connection takes the slot of the one that has owed
 * a line the longest, if that is over CTLSOCK_GRACE_MS (a watcher keeps
 * its slot).
 *
 * Invariant: no client can make it block, allocate or crash: every buffer
 * is made at open, writes never wait (a client that does not read its
 * replies is dropped), and a line over CTL_MAX_LINE is answered with an
 * error and skipped up to its newline.
 *
 * Threads: every call, the handler and the broadcast, on the daemon's loop
 * thread only; nothing here is safe from another thread or a signal
 * handler.
 */
#ifndef IMPACTD_CTLSOCK_H
#define IMPACTD_CTLSOCK_H

#include <stdbool.h>
#include <stdio.h>
#include <sys/types.h>

#include "ctlproto.h"

#define CTLSOCK_MAX_CLIENTS 16
#define CTLSOCK_MAX_REPLY (512 * 1024)	/* bytes of one reply line: a hit of 16 channels with a hammer (view.h) */
#define CTLSOCK_LINE_MS 15000	/* a client that is not watching sends a whole line within this,
				 * after it connects or after its last line, or is dropped */
#define CTLSOCK_GRACE_MS 1000	/* when every slot is taken, a client that has owed a line this
				 * long gives its slot to a new connection */

struct ctlsock;

/*
 * Called for each valid request of client (0..CTLSOCK_MAX_CLIENTS-1).
 * reply: a stream over the client's reply buffer; write one JSON object to
 * it, without a newline (ctlsock adds it). Writing nothing sends nothing.
 */
typedef void (*ctlsock_fn)(void *arg, struct ctlsock *s, int client, const struct ctl_request *req,
			   FILE *reply);

/*
 * Create the socket at path (borrowed), mode 0660, group group ("" or NULL:
 * the process's). A stale socket left by a dead daemon is replaced; a live
 * one is -EADDRINUSE, any other file there -EEXIST, an unknown group
 * -ENOENT. Each error is logged with the path. 0 on success.
 */
int ctlsock_open(struct ctlsock **out, const char *path, const char *group, ctlsock_fn fn,
		 void *arg);

/*
 * Wait up to timeout_ms (-1: forever, 0: not at all) for activity, then
 * accept, read and dispatch whatever is ready. Returns the number of
 * requests handled (valid or not), -EINTR when a signal interrupted the
 * wait, or another negative errno.
 */
int ctlsock_poll(struct ctlsock *s, int timeout_ms);

/*
 * Defer the reply to client's request: the handler writes nothing now, and
 * ctlsock_reply_held sends it later. A held client is never dropped for
 * idleness. Returns the connection's serial (0: no such client).
 */
unsigned ctlsock_hold(struct ctlsock *s, int client);
/*
 * The deferred reply: line to client, if it is still the connection of
 * serial (a slot is reused after a client leaves). 0, -ENOTCONN, or as
 * ctlsock_send.
 */
int ctlsock_reply_held(struct ctlsock *s, int client, unsigned serial, const char *line);

/* Subscribe client to (or remove it from) ctlsock_broadcast's lines. */
void ctlsock_set_watch(struct ctlsock *s, int client, bool on);

/*
 * Send line (a JSON object, no newline) to every watching client. Returns
 * the number reached; a client whose socket is full is dropped.
 */
int ctlsock_broadcast(struct ctlsock *s, const char *line);
/* The group the socket was given ([daemon] socket_group), or (gid_t)-1. */
gid_t ctlsock_get_gid(const struct ctlsock *s);

/* Send line (a JSON object, no newline) to one client. 0, or -ENOTCONN / -EPIPE. */
int ctlsock_send(struct ctlsock *s, int client, const char *line);

/* Number of connected clients. */
int ctlsock_get_clients(const struct ctlsock *s);

/* Close every client and the socket, and remove the socket file. NULL: no-op. */
void ctlsock_close(struct ctlsock *s);

#endif
