/*
 * ctlclient.c - the client side of the control socket (see ctlclient.h).
 */
#include "ctlclient.h"
#include "ctlproto.h"
#include "json.h"
#include "log.h"

#include <errno.h>
#include <stdio.h>
#include <stdlib.h>
#include <string.h>
#include <sys/socket.h>
#include <sys/un.h>
#include <unistd.h>

struct ctlclient {
	int fd;
	char path[sizeof(((struct sockaddr_un *)0)->sun_path)];
	char in[4096];			/* read ahead of the line being returned */
	size_t have, used;
};

int ctlclient_open(struct ctlclient **out, const char *path)
{
	struct sockaddr_un sa = { .sun_family = AF_UNIX };
	struct ctlclient *c;
	int err;

	if (strlen(path) >= sizeof(sa.sun_path)) {
		log_err("%s: a socket path is at most %zu bytes", path, sizeof(sa.sun_path) - 1);
		return -ENAMETOOLONG;
	}
	memcpy(sa.sun_path, path, strlen(path) + 1);
	if ((c = calloc(1, sizeof(*c))) == NULL)
		return -ENOMEM;
	memcpy(c->path, sa.sun_path, sizeof(c->path));
	if ((c->fd = socket(AF_UNIX, SOCK_STREAM | SOCK_CLOEXEC, 0)) < 0 ||
	    connect(c->fd, (struct sockaddr *)&sa, sizeof(sa)) < 0) {
		err = errno;
		if (err == EACCES || err == EPERM)	/* it runs: the socket is not ours to use */
			log_err("%s: permission denied: the socket belongs to impactd's group (its "
				"[daemon] socket_group); join that group, or ask with its rights", path);
		else if (err == ENOENT || err == ECONNREFUSED)
			log_err("%s: %s: no daemon listens there (is impactd running, with this "
				"[daemon] socket?)", path, strerror(err));
		else
			log_err("%s: %s", path, strerror(err));
		ctlclient_close(c);
		return -err;
	}
	*out = c;
	return 0;
}

void ctlclient_close(struct ctlclient *c)
{
	if (c == NULL)
		return;
	if (c->fd >= 0)
		close(c->fd);
	free(c);
}

int ctlclient_send(struct ctlclient *c, const char *cmd, const struct ctlclient_field *fl, size_t n)
{
	static char req[CTL_MAX_LINE + 2];
	FILE *f = fmemopen(req, sizeof(req) - 1, "w");
	int bad;

	if (f == NULL)
		return -ENOMEM;
	fprintf(f, "{\"v\":%d,\"cmd\":", CTL_VERSION);
	json_str(f, cmd);
	for (size_t i = 0; i < n; i++) {
		fputc(',', f);
		json_str(f, fl[i].key);
		fputc(':', f);
		if (fl[i].str)
			json_str(f, fl[i].str);
		else if (fl[i].boolean)
			fputs(fl[i].num ? "true" : "false", f);
		else
			fprintf(f, "%ld", fl[i].num);
	}
	fputs("}\n", f);
	bad = ferror(f);
	fclose(f);
	if (bad) {
		log_err("the request is longer than %d bytes", CTL_MAX_LINE);
		return -E2BIG;
	}
	if (send(c->fd, req, strlen(req), MSG_NOSIGNAL) < 0) {
		log_err("%s: the daemon closed the connection", c->path);
		return -EPIPE;
	}
	return 0;
}

int ctlclient_read(struct ctlclient *c, char *buf, size_t len)
{
	size_t n = 0;

	for (;;) {
		char ch;

		if (c->used == c->have) {
			ssize_t r = read(c->fd, c->in, sizeof(c->in));

			if (r < 0 && errno == EINTR)
				continue;
			if (r <= 0)
				return -EPIPE;
			c->have = (size_t)r;
			c->used = 0;
		}
		ch = c->in[c->used++];
		if (ch == '\n')
			break;
		if (n + 1 < len)
			buf[n++] = ch;
	}
	buf[n] = '\0';
	return 0;
}

bool ctlclient_ok(const char *line)
{
	char ok[8];

	return strcmp(ctlclient_field(line, "ok", ok, sizeof(ok)), "true") == 0;
}

const char *ctlclient_field(const char *line, const char *key, char *out, size_t len)
{
	char pat[64];
	const char *p;
	size_t n = 0;

	snprintf(pat, sizeof(pat), "\"%s\":", key);
	out[0] = '\0';
	if ((p = strstr(line, pat)) == NULL)
		return out;
	p += strlen(pat);
	if (*p == '"') {
		for (p++; *p && *p != '"' && n + 1 < len; p++)
			out[n++] = *p == '\\' && p[1] ? *++p : *p;
	} else {
		while (*p && !strchr(",}]", *p) && n + 1 < len)
			out[n++] = *p++;
	}
	out[n] = '\0';
	return out;
}
