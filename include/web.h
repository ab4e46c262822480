/*
 * web.h - the daemon's HTTP side (libmicrohttpd): the session's state, its
 * hits and levels as JSON, the operator's actions, and every event pushed
 * as Server-Sent Events.
 *
 * Routes: GET /api/status, /api/level, /api/hit?index=N (reading: open on
 * the bound address); POST /api/accept?index=N, /api/reject?index=N,
 * /api/start?wheel=W&... (start's fields and settings, named as on the
 * socket), /api/stop, /api/abort (actions: the token in an
 * "X-Impactd-Token" header, else 403); GET /api/events
 * (text/event-stream: one "data:" line per event, the lines impactctl
 * watch gets); GET /api/level/events (text/event-stream: the level
 * reply, 10 a second, while the reader stays); GET / and /FILE: the
 * page's static files, from
 * a directory. Each request becomes a control request line, parsed by
 * ctl_parse (ctlproto.h) as the socket's are, that the daemon's own
 * handler answers, under the daemon's lock: there is one
 * implementation of every command. Requests are bounded (headers, no
 * bodies, connections, a time limit); a malformed one gets 400.
 *
 * It does not know sessions or runs; it makes no decision. Threads: one
 * per connection (libmicrohttpd's); web_load, web_open, web_close and
 * web_broadcast from the daemon's loop (or main, before it).
 */
#ifndef IMPACTD_WEB_H
#define IMPACTD_WEB_H

#include <pthread.h>
#include <stdio.h>

#include "ctlproto.h"

#define WEB_MAX_CONNECTIONS 16
#define WEB_TIMEOUT_S 30		/* a connection idle this long is closed */
#define WEB_TOKEN_HEX 32		/* hex digits of the action token */
#define WEB_EVENTS 256			/* events kept for the event streams */

struct web;

/* The daemon's handler: req's reply into reply (one JSON object), under lock. */
typedef void (*web_fn)(void *arg, const struct ctl_request *req, FILE *reply);

struct web_params {
	const char *listen;		/* "HOST:PORT" (an IPv4 address; port 0: any free one) */
	const char *www;		/* the static files' directory ("" or absent: none) */
	const char *token;		/* [WEB_TOKEN_HEX] the actions' token, copied */
	web_fn fn;
	void *arg;
	pthread_mutex_t *lock;		/* held around every fn call */
};

/* Load the server (the part "web", mod.h), as web_open does first. 0, or -ELIBACC (logged). */
int web_load(void);
/* Listen. 0, or a negative errno (logged: the address, and why). */
int web_open(struct web **out, const struct web_params *p);
/* Stop listening, end the event streams, join the threads; NULL is a no-op. */
void web_close(struct web *w);
/* The port bound (the one asked, or the one given for 0). */
int web_get_port(const struct web *w);
/* One event line (JSON, no newline) to every event stream. */
void web_broadcast(struct web *w, const char *line);

/* A fresh token: WEB_TOKEN_HEX hex digits from getrandom, into hex [WEB_TOKEN_HEX + 1]. 0 or -errno. */
int web_make_token(char *hex);

#endif
