/*
 * webhttp.c - the daemon's HTTP side (see web.h and webhttp.h), over
 * libmicrohttpd with a thread per connection, so an event stream may wait
 * for its next event. Built as the part "web" (mod.h), so libmicrohttpd
 * and GnuTLS are mapped only by a daemon that serves the page.
 *
 * The events are a ring of the last WEB_EVENTS lines with a running count;
 * each stream keeps the count of the next line it sends, and one that fell
 * more than the ring behind skips to the oldest line kept. A waiting
 * stream looks every WEB_SLICE_MS whether its reader has closed the
 * connection, and ends then, so a page that went away frees its slot at
 * once.
 */
#include "webhttp.h"
#include "json.h"
#include "log.h"

#include <arpa/inet.h>
#include <errno.h>
#include <fcntl.h>
#include <microhttpd.h>
#include <poll.h>
#include <stdarg.h>
#include <stdbool.h>
#include <stdlib.h>
#include <string.h>
#include <sys/socket.h>
#include <sys/stat.h>
#include <time.h>
#include <unistd.h>

#define WEB_LINE 2048			/* bytes of one event line kept */
#define WEB_KEEPALIVE_S 5		/* an idle stream gets a comment this often */
#define WEB_SLICE_MS 100		/* a waiting stream looks this often whether its reader left */
#define WEB_LEVEL_MS 100		/* a level stream's period: 10 snapshots a second */

struct web {
	struct MHD_Daemon *mhd;
	struct web_params p;
	char token[WEB_TOKEN_HEX + 1];
	char www[1024];
	int port;
	pthread_mutex_t mu;		/* the events */
	pthread_cond_t cv;
	char (*ev)[WEB_LINE];		/* [WEB_EVENTS] */
	unsigned long head;		/* lines ever broadcast */
	bool closing;
};

/* One event stream's state: of the events, or of the level. */
struct stream {
	struct web *w;
	int fd;				/* its socket, to see the reader leave */
	unsigned long next;
	char out[WEB_LINE + 16];
	size_t len, off;
	bool level;			/* a level stream: a snapshot each WEB_LEVEL_MS */
	char *snap;			/* its last snapshot's event, out's place (malloc) */
	size_t sent;			/* snapshots sent */
};

static int body_marker, head_marker;

static void mhd_log(void *arg, const char *fmt, va_list ap)
{
	char msg[512];

	(void)arg;
	vsnprintf(msg, sizeof(msg), fmt, ap);
	msg[strcspn(msg, "\n")] = '\0';
	log_debug("web: %s", msg);	/* a page that leaves, a bad request: not the operator's concern */
}

static enum MHD_Result send_text(struct MHD_Connection *c, unsigned code, const char *type,
				 const char *text, size_t len)
{
	struct MHD_Response *r = MHD_create_response_from_buffer(len, (void *)text,
								 MHD_RESPMEM_MUST_COPY);
	enum MHD_Result rc;

	if (r == NULL)
		return MHD_NO;
	MHD_add_response_header(r, "Content-Type", type);
	MHD_add_response_header(r, "Cache-Control", "no-store");
	rc = MHD_queue_response(c, code, r);
	MHD_destroy_response(r);
	return rc;
}

/* {"v":1,"ok":false,"error":"why"} with code. */
static enum MHD_Result send_error(struct MHD_Connection *c, unsigned code, const char *why)
{
	char buf[1024];
	FILE *f = fmemopen(buf, sizeof(buf), "w");
	long n;

	if (f == NULL)
		return MHD_NO;
	fprintf(f, "{\"v\":%d,\"ok\":false,\"error\":", CTL_VERSION);
	json_str(f, why);
	fputs("}\n", f);
	n = ftell(f);
	fclose(f);
	return n > 0 && n < (long)sizeof(buf) ? send_text(c, code, "application/json", buf, (size_t)n)
	       : MHD_NO;
}

/* ---- the API ------------------------------------------------------------- */

/* Does the request carry the token? Compared in constant time. */
static bool has_token(const struct web *w, struct MHD_Connection *c)
{
	const char *t = MHD_lookup_connection_value(c, MHD_HEADER_KIND, "X-Impactd-Token");
	unsigned diff = 0;

	if (t == NULL || strlen(t) != WEB_TOKEN_HEX)
		return false;
	for (size_t i = 0; i < WEB_TOKEN_HEX; i++)
		diff |= (unsigned)(t[i] ^ w->token[i]);
	return diff == 0;
}

/* start's arguments, as the control socket names them; a number is sent as one */
static const char *const start_args[] = {
	"wheel", "operator", "notes", "averages", "trigger_channel", "trigger_level", "pretrigger",
	"window", "block", NULL,
};
static const char *const index_args[] = { "index", NULL };
static const char *const stop_args[] = { "force", NULL };
static const char *const no_args[] = { NULL };

/* The control request line for cmd with the query's args (those of names) into line [len]. */
static int request_line(struct MHD_Connection *c, const char *cmd, const char *const *names,
			char *line, size_t len)
{
	FILE *f = fmemopen(line, len, "w");
	int bad;

	if (f == NULL)
		return -ENOMEM;
	fprintf(f, "{\"v\":%d,\"cmd\":\"%s\"", CTL_VERSION, cmd);
	for (size_t i = 0; names[i]; i++) {
		const char *v = MHD_lookup_connection_value(c, MHD_GET_ARGUMENT_KIND, names[i]);
		size_t n = v ? strlen(v) : 0;

		if (v == NULL || n == 0)
			continue;	/* absent: the configuration's, or the parser says it is needed */
		fprintf(f, ",\"%s\":", names[i]);
		if (((strcmp(names[i], "index") == 0 || strcmp(names[i], "averages") == 0) && n < 10 &&
		     strspn(v, "0123456789") == n) ||
		    (strcmp(names[i], "force") == 0 && (strcmp(v, "true") == 0 || strcmp(v, "false") == 0)))
			fputs(v, f);
		else
			json_str(f, v);
	}
	fputc('}', f);
	fputc('\0', f);
	bad = ferror(f) || ftell(f) >= (long)len;
	fclose(f);
	return bad ? -E2BIG : 0;
}

/*
 * What /api/NAME asks, parsed as the control socket parses a request (the
 * same checks, the same messages), into req; the HTTP error when it is not
 * a request, with why [len].
 */
static unsigned api_request(struct web *w, struct MHD_Connection *c, const char *method,
			    const char *name, struct ctl_request *req, char *why, size_t len)
{
	static const struct { const char *name; bool post; const char *const *args; } routes[] = {
		{ "status", false, no_args }, { "level", false, no_args }, { "hit", false, index_args },
		{ "accept", true, index_args }, { "reject", true, index_args },
		{ "start", true, start_args }, { "stop", true, stop_args }, { "abort", true, no_args },
	};
	char line[CTL_MAX_LINE + 1];

	for (size_t i = 0; i < sizeof(routes) / sizeof(routes[0]); i++) {
		if (strcmp(name, routes[i].name) != 0)
			continue;
		if (strcmp(method, routes[i].post ? "POST" : "GET") != 0) {
			snprintf(why, len, "%s", routes[i].post ? "an action is a POST" : "a reading is a GET");
			return MHD_HTTP_METHOD_NOT_ALLOWED;
		}
		if (routes[i].post && !has_token(w, c)) {
			snprintf(why, len, "an action needs the token (impactctl web prints the page's "
				 "address with it)");
			return MHD_HTTP_FORBIDDEN;
		}
		if (request_line(c, name, routes[i].args, line, sizeof(line)) < 0) {
			snprintf(why, len, "the request is longer than %d bytes", CTL_MAX_LINE);
			return MHD_HTTP_URI_TOO_LONG;
		}
		if (ctl_parse(line, strlen(line), req, why, len) < 0)
			return MHD_HTTP_BAD_REQUEST;
		return 0;
	}
	snprintf(why, len, "no such API (status, level, level/events, hit, events; POST accept, reject, "
		 "start, stop, abort)");
	return MHD_HTTP_NOT_FOUND;
}

static enum MHD_Result api(struct web *w, struct MHD_Connection *c, const char *method,
			   const char *name)
{
	struct ctl_request req;
	char why[256];
	unsigned code = api_request(w, c, method, name, &req, why, sizeof(why));
	char *buf = NULL;
	size_t len = 0;
	enum MHD_Result rc;
	FILE *f;

	if (code)
		return send_error(c, code, why);
	if ((f = open_memstream(&buf, &len)) == NULL)
		return send_error(c, MHD_HTTP_INTERNAL_SERVER_ERROR, "out of memory");
	pthread_mutex_lock(w->p.lock);
	w->p.fn(w->p.arg, &req, f);
	pthread_mutex_unlock(w->p.lock);
	fputc('\n', f);
	if (fclose(f) != 0 || buf == NULL) {
		free(buf);
		return send_error(c, MHD_HTTP_INTERNAL_SERVER_ERROR, "out of memory");
	}
	/* the daemon said no (no session, no such hit): a conflict with the state, said in JSON */
	rc = send_text(c, strstr(buf, "\"ok\":true") ? MHD_HTTP_OK : MHD_HTTP_CONFLICT,
		       "application/json", buf, len);
	free(buf);
	return rc;
}

/* ---- the event streams --------------------------------------------------- */

/* Has the peer of socket fd closed it? (A reader never sends on an event stream.) */
static bool gone(int fd)
{
	struct pollfd p = { .fd = fd, .events = POLLIN | POLLRDHUP };
	char c;

	if (fd < 0 || poll(&p, 1, 0) != 1)
		return false;
	return (p.revents & (POLLRDHUP | POLLHUP | POLLERR)) ||
	       recv(fd, &c, 1, MSG_PEEK | MSG_DONTWAIT) == 0;
}

/* ms from now on CLOCK_REALTIME (w->cv's clock), into t. */
static void deadline(struct timespec *t, long ms)
{
	clock_gettime(CLOCK_REALTIME, t);
	t->tv_nsec += ms * 1000000L;
	if (t->tv_nsec >= 1000000000L) {
		t->tv_sec++;
		t->tv_nsec -= 1000000000L;
	}
}

/* Wait on w->cv (w->mu held) for a new event, or WEB_SLICE_MS: then look whether the reader left. */
static void wait_slice(struct web *w)
{
	struct timespec t;

	deadline(&t, WEB_SLICE_MS);
	pthread_cond_timedwait(&w->cv, &w->mu, &t);
}

/* What is left of the event in from [st->len] from st->off, up to max bytes, into buf. */
static ssize_t copy_out(struct stream *st, const char *from, char *buf, size_t max)
{
	size_t n = st->len - st->off < max ? st->len - st->off : max;

	memcpy(buf, from + st->off, n);
	st->off += n;
	return (ssize_t)n;
}

static ssize_t stream_read(void *arg, uint64_t pos, char *buf, size_t max)
{
	struct stream *st = arg;
	struct web *w = st->w;

	(void)pos;
	if (st->off == st->len) {
		time_t until = time(NULL) + WEB_KEEPALIVE_S;

		pthread_mutex_lock(&w->mu);
		while (st->next == w->head && !w->closing && time(NULL) < until) {
			if (gone(st->fd)) {
				pthread_mutex_unlock(&w->mu);
				return MHD_CONTENT_READER_END_OF_STREAM;	/* its slot is free again */
			}
			wait_slice(w);
		}
		if (w->closing) {
			pthread_mutex_unlock(&w->mu);
			return MHD_CONTENT_READER_END_OF_STREAM;
		}
		if (st->next == w->head) {	/* nothing for a while: a comment keeps it open */
			st->len = (size_t)snprintf(st->out, sizeof(st->out), ": idle\n\n");
		} else {
			if (w->head - st->next > WEB_EVENTS)	/* fell behind: the oldest kept */
				st->next = w->head - WEB_EVENTS;
			st->len = (size_t)snprintf(st->out, sizeof(st->out), "data: %s\n\n",
						   w->ev[st->next % WEB_EVENTS]);
			st->next++;
		}
		pthread_mutex_unlock(&w->mu);
		st->off = 0;
	}
	return copy_out(st, st->out, buf, max);
}

/* Sleep until `until` (CLOCK_REALTIME), w->closing or the reader leaving. false: end the stream. */
static bool level_wait(struct stream *st, const struct timespec *until)
{
	struct web *w = st->w;
	bool go_on = true;

	pthread_mutex_lock(&w->mu);
	for (;;) {
		struct timespec now;

		if (w->closing || gone(st->fd)) {
			go_on = false;
			break;
		}
		clock_gettime(CLOCK_REALTIME, &now);
		if (now.tv_sec > until->tv_sec || (now.tv_sec == until->tv_sec &&
						   now.tv_nsec >= until->tv_nsec))
			break;
		pthread_cond_timedwait(&w->cv, &w->mu, until);	/* an event wakes it early: on */
	}
	pthread_mutex_unlock(&w->mu);
	return go_on;
}

/* A level stream: the daemon's level reply as one event each WEB_LEVEL_MS. */
static ssize_t level_read(void *arg, uint64_t pos, char *buf, size_t max)
{
	struct stream *st = arg;
	struct web *w = st->w;

	(void)pos;
	if (st->off == st->len) {
		struct ctl_request req = { .version = CTL_VERSION, .cmd = CTL_LEVEL };
		struct timespec until;
		size_t len = 0;
		char *ev = NULL;
		FILE *f;

		deadline(&until, WEB_LEVEL_MS);
		if ((st->sent && !level_wait(st, &until)) || (f = open_memstream(&ev, &len)) == NULL)
			return MHD_CONTENT_READER_END_OF_STREAM;
		fputs("data: ", f);
		pthread_mutex_lock(w->p.lock);
		w->p.fn(w->p.arg, &req, f);
		pthread_mutex_unlock(w->p.lock);
		fputs("\n\n", f);
		if (fclose(f) != 0 || ev == NULL) {
			free(ev);
			return MHD_CONTENT_READER_END_WITH_ERROR;
		}
		free(st->snap);
		st->snap = ev;
		st->len = len;
		st->off = 0;
		st->sent++;
	}
	return copy_out(st, st->snap, buf, max);
}

static void stream_free(void *arg)
{
	struct stream *st = arg;

	free(st->snap);
	free(st);
}

/* GET /api/events (level false) or /api/level/events (level true): a stream of events. */
static enum MHD_Result events(struct web *w, struct MHD_Connection *c, bool level)
{
	struct stream *st = calloc(1, sizeof(*st));
	struct MHD_Response *r;
	enum MHD_Result rc;

	if (st == NULL)
		return send_error(c, MHD_HTTP_INTERNAL_SERVER_ERROR, "out of memory");
	st->w = w;
	st->level = level;
	{
		const union MHD_ConnectionInfo *ci =
			MHD_get_connection_info(c, MHD_CONNECTION_INFO_CONNECTION_FD);

		st->fd = ci ? ci->connect_fd : -1;
	}
	pthread_mutex_lock(&w->mu);
	st->next = w->head;		/* from now on */
	pthread_mutex_unlock(&w->mu);
	if ((r = MHD_create_response_from_callback(MHD_SIZE_UNKNOWN, 16384, level ? level_read
						   : stream_read, st, stream_free)) == NULL) {
		free(st);
		return MHD_NO;
	}
	MHD_add_response_header(r, "Content-Type", "text/event-stream");
	MHD_add_response_header(r, "Cache-Control", "no-store");
	rc = MHD_queue_response(c, MHD_HTTP_OK, r);
	MHD_destroy_response(r);
	return rc;
}

/* ---- the page's files ---------------------------------------------------- */

static const char *content_type(const char *name)
{
	static const struct { const char *ext, *type; } t[] = {
		{ ".html", "text/html; charset=utf-8" }, { ".js", "text/javascript; charset=utf-8" },
		{ ".css", "text/css; charset=utf-8" }, { ".svg", "image/svg+xml" },
		{ ".png", "image/png" }, { ".json", "application/json" },
	};
	size_t n = strlen(name);

	for (size_t i = 0; i < sizeof(t) / sizeof(t[0]); i++)
		if (n > strlen(t[i].ext) && strcmp(name + n - strlen(t[i].ext), t[i].ext) == 0)
			return t[i].type;
	return "application/octet-stream";
}

/* GET /NAME: a file of the page's directory, one path segment of [A-Za-z0-9._-], not hidden. */
static enum MHD_Result file(struct web *w, struct MHD_Connection *c, const char *url)
{
	const char *name = strcmp(url, "/") == 0 ? "index.html" : url + 1;
	char path[1400];
	struct MHD_Response *r;
	struct stat sb;
	enum MHD_Result rc;
	int fd;

	if (name[0] == '.' || name[0] == '\0' || strspn(name, "abcdefghijklmnopqrstuvwxyz"
	    "ABCDEFGHIJKLMNOPQRSTUVWXYZ0123456789._-") != strlen(name))
		return send_error(c, MHD_HTTP_NOT_FOUND, "no such file");
	if (w->www[0] == '\0' || access(w->www, F_OK) != 0)
		return send_error(c, MHD_HTTP_NOT_FOUND, "the page is not installed here; its API is "
				  "under /api/");
	snprintf(path, sizeof(path), "%s/%s", w->www, name);
	if ((fd = open(path, O_RDONLY | O_CLOEXEC)) < 0 || fstat(fd, &sb) != 0 || !S_ISREG(sb.st_mode)) {
		if (fd >= 0)
			close(fd);
		return send_error(c, MHD_HTTP_NOT_FOUND, "no such file");
	}
	if ((r = MHD_create_response_from_fd((uint64_t)sb.st_size, fd)) == NULL) {
		close(fd);
		return MHD_NO;
	}
	MHD_add_response_header(r, "Content-Type", content_type(name));
	rc = MHD_queue_response(c, MHD_HTTP_OK, r);
	MHD_destroy_response(r);
	return rc;
}

/* ---- the server ---------------------------------------------------------- */

static enum MHD_Result handle(void *arg, struct MHD_Connection *c, const char *url,
			      const char *method, const char *version, const char *upload,
			      size_t *upload_size, void **state)
{
	struct web *w = arg;

	(void)version, (void)upload;
	if (*state == NULL) {		/* the headers: the body, if any, comes next */
		*state = &head_marker;
		return MHD_YES;
	}
	if (*upload_size) {		/* a request has no body: drop it, say so at the end */
		*upload_size = 0;
		*state = &body_marker;
		return MHD_YES;
	}
	if (*state == &body_marker)
		return send_error(c, MHD_HTTP_CONTENT_TOO_LARGE, "a request has no body");
	if (strcmp(url, "/api/events") == 0 || strcmp(url, "/api/level/events") == 0)
		return strcmp(method, "GET") == 0 ? events(w, c, url[5] == 'l')
		       : send_error(c, MHD_HTTP_METHOD_NOT_ALLOWED, "a reading is a GET");
	if (strncmp(url, "/api/", 5) == 0)
		return api(w, c, method, url + 5);
	if (strcmp(method, "GET") != 0 && strcmp(method, "HEAD") != 0)
		return send_error(c, MHD_HTTP_METHOD_NOT_ALLOWED, "the page's files are a GET");
	return file(w, c, url);
}

/* "HOST:PORT", an IPv4 address, into sa. 0 or -EINVAL. */
static int parse_listen(const char *s, struct sockaddr_in *sa)
{
	const char *colon = strrchr(s, ':');
	char host[64], *end;
	long port;

	if (colon == NULL || colon == s || (size_t)(colon - s) >= sizeof(host))
		return -EINVAL;
	memcpy(host, s, (size_t)(colon - s));
	host[colon - s] = '\0';
	port = strtol(colon + 1, &end, 10);
	if (*end || end == colon + 1 || port < 0 || port > 65535)
		return -EINVAL;
	memset(sa, 0, sizeof(*sa));
	sa->sin_family = AF_INET;
	sa->sin_port = htons((uint16_t)port);
	return inet_pton(AF_INET, host, &sa->sin_addr) == 1 ? 0 : -EINVAL;
}

static void http_close(struct web *w);

static int http_open(struct web **out, const struct web_params *p)
{
	struct sockaddr_in sa;
	const union MHD_DaemonInfo *info;
	struct web *w;

	if (parse_listen(p->listen, &sa) < 0) {
		log_err("[daemon] http: '%s' is not HOST:PORT (an IPv4 address, or off)", p->listen);
		return -EINVAL;
	}
	if ((w = calloc(1, sizeof(*w))) == NULL || (w->ev = calloc(WEB_EVENTS, WEB_LINE)) == NULL) {
		free(w);
		return -ENOMEM;
	}
	w->p = *p;
	snprintf(w->token, sizeof(w->token), "%s", p->token);
	snprintf(w->www, sizeof(w->www), "%s", p->www ? p->www : "");
	pthread_mutex_init(&w->mu, NULL);
	pthread_cond_init(&w->cv, NULL);
	w->mhd = MHD_start_daemon(MHD_USE_THREAD_PER_CONNECTION | MHD_USE_INTERNAL_POLLING_THREAD |
				  MHD_USE_ERROR_LOG, 0, NULL, NULL, handle, w,
				  MHD_OPTION_EXTERNAL_LOGGER, mhd_log, NULL,
				  MHD_OPTION_SOCK_ADDR, (struct sockaddr *)&sa,
				  MHD_OPTION_CONNECTION_LIMIT, (unsigned)WEB_MAX_CONNECTIONS,
				  MHD_OPTION_PER_IP_CONNECTION_LIMIT, (unsigned)(WEB_MAX_CONNECTIONS / 2),
				  MHD_OPTION_CONNECTION_TIMEOUT, (unsigned)WEB_TIMEOUT_S,
				  MHD_OPTION_CONNECTION_MEMORY_LIMIT, (size_t)32768, MHD_OPTION_END);
	if (w->mhd == NULL) {
		log_err("[daemon] http %s: cannot listen there (taken, or not this machine's "
			"address): the page is not served", p->listen);
		http_close(w);
		return -EADDRINUSE;
	}
	info = MHD_get_daemon_info(w->mhd, MHD_DAEMON_INFO_BIND_PORT);
	w->port = info ? info->port : ntohs(sa.sin_port);
	*out = w;
	return 0;
}

static void http_close(struct web *w)
{
	if (w == NULL)
		return;
	pthread_mutex_lock(&w->mu);
	w->closing = true;		/* the streams end, their threads can be joined */
	pthread_cond_broadcast(&w->cv);
	pthread_mutex_unlock(&w->mu);
	if (w->mhd)
		MHD_stop_daemon(w->mhd);
	pthread_mutex_destroy(&w->mu);
	pthread_cond_destroy(&w->cv);
	free(w->ev);
	free(w);
}

static int http_get_port(const struct web *w)
{
	return w->port;
}

static void http_broadcast(struct web *w, const char *line)
{
	if (w == NULL)
		return;
	pthread_mutex_lock(&w->mu);
	snprintf(w->ev[w->head % WEB_EVENTS], WEB_LINE, "%s", line);
	w->head++;
	pthread_cond_broadcast(&w->cv);
	pthread_mutex_unlock(&w->mu);
}

const struct webhttp_ops webhttp_ops = {
	.open = http_open,
	.close = http_close,
	.get_port = http_get_port,
	.broadcast = http_broadcast,
};
