/*
 * ctlsock.c - the control socket (see ctlsock.h).
 *
 * One poll(2) over the listening socket and the clients. Each client has a
 * line buffer of CTL_MAX_LINE + 1 bytes and a reply buffer with a stdio
 * stream over it, both made at open.
 */
#include "ctlsock.h"

#include "json.h"
#include "log.h"

#include <errno.h>
#include <fcntl.h>
#include <grp.h>
#include <poll.h>
#include <stdint.h>
#include <stdlib.h>
#include <string.h>
#include <sys/socket.h>
#include <sys/stat.h>
#include <sys/un.h>
#include <time.h>
#include <unistd.h>

struct client {
	int fd;				/* -1: free slot */
	uint64_t owed_ms;		/* since when it owes a complete line (connect, last line) */
	unsigned serial;		/* this connection's number: a slot is reused */
	bool held;			/* awaits a reply the handler deferred (ctlsock_hold) */
	bool watching;
	bool discarding;		/* skipping the rest of an oversized line */
	size_t len;
	char in[CTL_MAX_LINE + 1];
	char out[CTLSOCK_MAX_REPLY + 2];
	FILE *reply;			/* fmemopen over out */
};

struct ctlsock {
	int fd;
	bool bound;			/* the socket file is ours to remove */
	char path[sizeof(((struct sockaddr_un *)0)->sun_path)];
	ctlsock_fn fn;
	void *arg;
	int nclients;
	unsigned serial;		/* connections accepted so far */
	gid_t gid;			/* the socket's group, or -1 */
	struct client c[CTLSOCK_MAX_CLIENTS];
};

static uint64_t now_ms(void)
{
	struct timespec t;

	clock_gettime(CLOCK_MONOTONIC, &t);
	return (uint64_t)t.tv_sec * 1000u + (uint64_t)t.tv_nsec / 1000000u;
}

static void drop(struct ctlsock *s, struct client *c)
{
	if (c->fd < 0)
		return;
	close(c->fd);
	c->fd = -1;
	c->watching = c->discarding = c->held = false;
	c->len = 0;
	s->nclients--;
}

/* send exactly n bytes without waiting; a client that cannot take them is dropped */
static int send_all(struct ctlsock *s, struct client *c, const char *buf, size_t n)
{
	ssize_t w = send(c->fd, buf, n, MSG_NOSIGNAL | MSG_DONTWAIT);

	if (w == (ssize_t)n)
		return 0;
	log_warn("control socket: dropping client %d: %s", (int)(c - s->c),
		 w >= 0 || errno == EAGAIN || errno == EWOULDBLOCK ? "it does not read what it is sent"
		 : strerror(errno));
	drop(s, c);
	return -EPIPE;
}

/* begin a reply in c->out */
static FILE *reply_begin(struct client *c)
{
	clearerr(c->reply);
	rewind(c->reply);
	return c->reply;
}

/* finish and send the reply; an empty one sends nothing */
static void reply_end(struct ctlsock *s, struct client *c)
{
	long n;

	fflush(c->reply);
	n = ftell(c->reply);
	if (n <= 0)
		return;
	if (ferror(c->reply) || n >= CTLSOCK_MAX_REPLY) {
		log_err("control socket: a reply longer than %d bytes was cut", CTLSOCK_MAX_REPLY);
		n = snprintf(c->out, sizeof(c->out), "{\"v\":1,\"ok\":false,\"error\":\"reply too long\"}");
	}
	c->out[n++] = '\n';
	send_all(s, c, c->out, (size_t)n);
}

static void reply_error(struct ctlsock *s, struct client *c, const char *msg)
{
	FILE *f = reply_begin(c);

	fprintf(f, "{\"v\":%d,\"ok\":false,\"error\":", CTL_VERSION);
	json_str(f, msg);
	fputc('}', f);
	reply_end(s, c);
}

static void handle_line(struct ctlsock *s, struct client *c, const char *line, size_t n)
{
	struct ctl_request req;
	char err[256];

	if (n > 0 && line[n - 1] == '\r')
		n--;
	if (ctl_parse(line, n, &req, err, sizeof(err)) < 0) {
		reply_error(s, c, err);
		return;
	}
	s->fn(s->arg, s, (int)(c - s->c), &req, reply_begin(c));
	if (c->fd >= 0)
		reply_end(s, c);
}

/* read what the client sent and handle each complete line; returns requests handled */
static int serve(struct ctlsock *s, struct client *c)
{
	int handled = 0;

	for (;;) {
		ssize_t r = recv(c->fd, c->in + c->len, sizeof(c->in) - c->len, MSG_DONTWAIT);
		size_t start = 0;

		if (r < 0 && errno == EINTR)
			continue;
		if (r < 0 && (errno == EAGAIN || errno == EWOULDBLOCK))
			return handled;
		if (r <= 0) {	/* EOF or error: an unterminated last line has no one to answer */
			drop(s, c);
			return handled;
		}
		c->len += (size_t)r;
		for (size_t i = 0; i < c->len && c->fd >= 0; i++) {
			if (c->in[i] != '\n')
				continue;
			if (c->discarding) {
				c->discarding = false;	/* answered when it overflowed */
			} else {
				handle_line(s, c, c->in + start, i - start);
				handled++;
			}
			c->owed_ms = now_ms();	/* a line: its time starts again */
			start = i + 1;
		}
		if (c->fd < 0)
			return handled;
		memmove(c->in, c->in + start, c->len - start);
		c->len -= start;
		if (c->len == sizeof(c->in)) {	/* a full buffer and no newline */
			if (!c->discarding) {
				char msg[64];

				snprintf(msg, sizeof(msg), "a request longer than %d bytes", CTL_MAX_LINE);
				reply_error(s, c, msg);
				handled++;
			}
			c->discarding = true;
			c->len = 0;
			if (c->fd < 0)
				return handled;
		}
	}
}

/* The client that is not watching and has owed a line the longest, over the grace; or NULL. */
static struct client *most_overdue(struct ctlsock *s)
{
	struct client *worst = NULL;
	uint64_t now = now_ms();

	for (int i = 0; i < CTLSOCK_MAX_CLIENTS; i++) {
		struct client *c = &s->c[i];

		if (c->fd >= 0 && !c->watching && !c->held && now - c->owed_ms > CTLSOCK_GRACE_MS &&
		    (!worst || c->owed_ms < worst->owed_ms))
			worst = c;
	}
	return worst;
}

/* Drop every client that is not watching and has owed a complete line for too long. */
static void drop_idle(struct ctlsock *s)
{
	uint64_t now = now_ms();

	for (int i = 0; i < CTLSOCK_MAX_CLIENTS; i++) {
		struct client *c = &s->c[i];

		if (c->fd >= 0 && !c->watching && !c->held && now - c->owed_ms > CTLSOCK_LINE_MS) {
			log_warn("control socket: dropping client %d: no complete request within %d ms", i,
				 CTLSOCK_LINE_MS);
			drop(s, c);
		}
	}
}

static void accept_clients(struct ctlsock *s)
{
	for (;;) {
		int fd = accept4(s->fd, NULL, NULL, SOCK_NONBLOCK | SOCK_CLOEXEC);
		struct client *c = NULL;

		if (fd < 0) {
			if (errno != EAGAIN && errno != EWOULDBLOCK && errno != EINTR)
				log_warn("control socket: accept: %s", strerror(errno));
			return;
		}
		for (int i = 0; i < CTLSOCK_MAX_CLIENTS && !c; i++)
			if (s->c[i].fd < 0)
				c = &s->c[i];
		if (!c && (c = most_overdue(s)) != NULL) {	/* a new request gets a slot */
			log_warn("control socket: dropping client %d for a new one: no request for %llu ms",
				 (int)(c - s->c), (unsigned long long)(now_ms() - c->owed_ms));
			drop(s, c);
		}
		if (!c) {
			static const char busy[] = "{\"v\":1,\"ok\":false,\"error\":\"too many clients\"}\n";

			if (send(fd, busy, sizeof(busy) - 1, MSG_NOSIGNAL | MSG_DONTWAIT) < 0)
				log_debug("control socket: refusing a client: %s", strerror(errno));
			close(fd);
			continue;
		}
		c->fd = fd;
		c->len = 0;
		c->owed_ms = now_ms();
		c->serial = ++s->serial;
		c->watching = c->discarding = false;
		s->nclients++;
	}
}

int ctlsock_poll(struct ctlsock *s, int timeout_ms)
{
	struct pollfd p[1 + CTLSOCK_MAX_CLIENTS];
	int map[1 + CTLSOCK_MAX_CLIENTS];
	int n = 0, handled = 0;

	p[n].fd = s->fd, p[n].events = POLLIN, map[n++] = -1;
	for (int i = 0; i < CTLSOCK_MAX_CLIENTS; i++)
		if (s->c[i].fd >= 0)
			p[n].fd = s->c[i].fd, p[n].events = POLLIN, map[n++] = i;
	if (poll(p, (nfds_t)n, timeout_ms) < 0)
		return -errno;
	for (int k = 1; k < n; k++)
		if (p[k].revents && s->c[map[k]].fd == p[k].fd)
			handled += serve(s, &s->c[map[k]]);
	drop_idle(s);
	if (p[0].revents & POLLIN)
		accept_clients(s);
	return handled;
}

void ctlsock_set_watch(struct ctlsock *s, int client, bool on)
{
	if (client >= 0 && client < CTLSOCK_MAX_CLIENTS && s->c[client].fd >= 0)
		s->c[client].watching = on;
}

unsigned ctlsock_hold(struct ctlsock *s, int client)
{
	if (client < 0 || client >= CTLSOCK_MAX_CLIENTS || s->c[client].fd < 0)
		return 0;
	s->c[client].held = true;
	return s->c[client].serial;
}

static int send_line(struct ctlsock *s, struct client *c, const char *line, size_t n)
{
	memcpy(c->out, line, n);
	c->out[n] = '\n';
	return send_all(s, c, c->out, n + 1);
}

int ctlsock_reply_held(struct ctlsock *s, int client, unsigned serial, const char *line)
{
	struct client *c;

	if (client < 0 || client >= CTLSOCK_MAX_CLIENTS || serial == 0)
		return -ENOTCONN;
	c = &s->c[client];
	if (c->fd < 0 || c->serial != serial || !c->held)
		return -ENOTCONN;	/* it left; the slot may be another's now */
	c->held = false;
	c->owed_ms = now_ms();
	return ctlsock_send(s, client, line);
}

int ctlsock_send(struct ctlsock *s, int client, const char *line)
{
	size_t n = strlen(line);

	if (n > CTLSOCK_MAX_REPLY)
		return -E2BIG;
	if (client < 0 || client >= CTLSOCK_MAX_CLIENTS || s->c[client].fd < 0)
		return -ENOTCONN;
	return send_line(s, &s->c[client], line, n);
}

int ctlsock_broadcast(struct ctlsock *s, const char *line)
{
	size_t n = strlen(line);
	int reached = 0;

	if (n > CTLSOCK_MAX_REPLY)
		return -E2BIG;
	for (int i = 0; i < CTLSOCK_MAX_CLIENTS; i++)
		if (s->c[i].fd >= 0 && s->c[i].watching)
			reached += send_line(s, &s->c[i], line, n) == 0;
	return reached;
}

gid_t ctlsock_get_gid(const struct ctlsock *s)
{
	return s->gid;
}

int ctlsock_get_clients(const struct ctlsock *s)
{
	return s->nclients;
}

/* Is a daemon answering at path? Removes the file when it is a dead socket. */
static int claim_path(const char *path, const struct sockaddr_un *sa)
{
	struct stat st;
	int fd, rc;

	if (lstat(path, &st) < 0)
		return errno == ENOENT ? 0 : -errno;
	if (!S_ISSOCK(st.st_mode)) {
		log_err("%s: exists and is not a socket; not replacing it", path);
		return -EEXIST;
	}
	if ((fd = socket(AF_UNIX, SOCK_STREAM | SOCK_CLOEXEC, 0)) < 0)
		return -errno;
	rc = connect(fd, (const struct sockaddr *)sa, sizeof(*sa));
	close(fd);
	if (rc == 0) {
		log_err("%s: another daemon is listening on it", path);
		return -EADDRINUSE;
	}
	if (unlink(path) < 0)
		return -errno;
	log_info("%s: replaced a stale socket", path);
	return 0;
}

int ctlsock_open(struct ctlsock **out, const char *path, const char *group, ctlsock_fn fn,
		 void *arg)
{
	struct sockaddr_un sa = { .sun_family = AF_UNIX };
	struct ctlsock *s;
	gid_t gid = (gid_t)-1;
	mode_t old;
	int rc;

	*out = NULL;
	if (!path || !fn)
		return -EINVAL;
	if (strlen(path) >= sizeof(sa.sun_path)) {
		log_err("%s: a socket path is at most %zu bytes", path, sizeof(sa.sun_path) - 1);
		return -ENAMETOOLONG;
	}
	if (group && group[0]) {
		struct group gr, *res = NULL;
		char buf[4096];

		if ((rc = getgrnam_r(group, &gr, buf, sizeof(buf), &res)) != 0 || !res) {
			log_err("socket_group '%s': %s", group, rc ? strerror(rc) : "no such group");
			return rc ? -rc : -ENOENT;
		}
		gid = gr.gr_gid;
	}
	memcpy(sa.sun_path, path, strlen(path) + 1);
	if ((s = calloc(1, sizeof(*s))) == NULL)
		return -ENOMEM;
	s->fd = -1;
	s->gid = gid;
	s->fn = fn, s->arg = arg;
	snprintf(s->path, sizeof(s->path), "%s", path);
	for (int i = 0; i < CTLSOCK_MAX_CLIENTS; i++) {
		s->c[i].fd = -1;
		if ((s->c[i].reply = fmemopen(s->c[i].out, CTLSOCK_MAX_REPLY + 1, "w")) == NULL) {
			rc = -errno;
			goto fail;
		}
	}
	if ((rc = claim_path(path, &sa)) < 0)
		goto fail;
	if ((s->fd = socket(AF_UNIX, SOCK_STREAM | SOCK_NONBLOCK | SOCK_CLOEXEC, 0)) < 0) {
		rc = -errno;
		goto fail;
	}
	old = umask(0117);	/* the file is born 0660: never briefly wider */
	rc = bind(s->fd, (struct sockaddr *)&sa, sizeof(sa)) < 0 ? -errno : 0;
	umask(old);
	s->bound = rc == 0;
	if (rc == 0 && chmod(path, 0660) < 0)
		rc = -errno;
	if (rc == 0 && gid != (gid_t)-1 && chown(path, (uid_t)-1, gid) < 0)
		rc = -errno;
	if (rc == 0 && listen(s->fd, CTLSOCK_MAX_CLIENTS) < 0)
		rc = -errno;
	if (rc < 0) {
		log_err("%s: %s", path, strerror(-rc));
		goto fail;
	}
	*out = s;
	return 0;
fail:
	ctlsock_close(s);
	return rc;
}

void ctlsock_close(struct ctlsock *s)
{
	if (!s)
		return;
	for (int i = 0; i < CTLSOCK_MAX_CLIENTS; i++) {
		drop(s, &s->c[i]);
		if (s->c[i].reply)
			fclose(s->c[i].reply);
	}
	if (s->fd >= 0)
		close(s->fd);
	if (s->bound)
		unlink(s->path);
	free(s);
}
