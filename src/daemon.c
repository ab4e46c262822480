/*
 * daemon.c - impactd's daemon mode (see daemon.h).
 *
 * One thread: ctlsock_poll with a DAEMON_TICK_MS timeout, then the flags
 * the signal handlers set, then the watchdog.
 */
#include "daemon.h"

#include "cfg.h"
#include "ctlsock.h"
#include "json.h"
#include "log.h"

#include <errno.h>
#include <stdbool.h>
#include <stdint.h>
#include <stdio.h>
#include <string.h>
#include <systemd/sd-daemon.h>
#include <time.h>
#include <unistd.h>

struct daemon {
	const struct daemon_opts *o;
	struct cfg cfg;		/* the running configuration */
	struct cfg next;	/* a reload is parsed here, then copied over cfg */
	char socket[CFG_PATH_MAX];	/* the socket in use (a reload does not move it) */
};

/* Load o->config (or the defaults) and the overrides into c. 0 or -EINVAL (logged). */
static int load(const struct daemon_opts *o, struct cfg *c)
{
	int rc = o->config ? cfg_load(c, o->config) : cfg_defaults(c);

	for (size_t i = 0; rc == 0 && i < o->nsets; i++)
		rc = cfg_set(c, o->sets[i]);
	if (rc == 0 && o->db) {
		if (strlen(o->db) >= sizeof(c->store.db)) {
			log_err("%s: path too long", o->db);
			return -EINVAL;
		}
		snprintf(c->store.db, sizeof(c->store.db), "%s", o->db);
	}
	if (rc == 0 && o->socket) {
		if (strlen(o->socket) >= sizeof(c->daemon.socket)) {
			log_err("%s: path too long", o->socket);
			return -EINVAL;
		}
		snprintf(c->daemon.socket, sizeof(c->daemon.socket), "%s", o->socket);
	}
	return rc < 0 ? -EINVAL : 0;
}

static void reply_status(struct daemon *d, FILE *f)
{
	fprintf(f, "{\"v\":%d,\"ok\":true,\"state\":\"idle\",\"session\":null,\"last_hit\":null,"
		"\"device\":{\"driver\":", CTL_VERSION);
	json_str(f, d->cfg.acq.driver);
	fputs(",\"sample_rate\":", f);
	json_num(f, d->cfg.acq.sample_rate);
	fputs(",\"channels\":[", f);
	for (size_t i = 0; i < d->cfg.nch; i++) {
		fputs(i ? "," : "", f);
		json_str(f, d->cfg.ch[i].name);
	}
	fputs("],\"overruns\":0},\"config\":", f);
	json_str(f, d->cfg.origin);
	fputc('}', f);
}

static void on_request(void *arg, struct ctlsock *s, int client, const struct ctl_request *req,
		       FILE *reply)
{
	struct daemon *d = arg;

	switch (req->cmd) {
	case CTL_STATUS:
		reply_status(d, reply);
		break;
	case CTL_WATCH:
		ctlsock_set_watch(s, client, true);
		fprintf(reply, "{\"v\":%d,\"ok\":true,\"watching\":true}", CTL_VERSION);
		break;
	default:
		fprintf(reply, "{\"v\":%d,\"ok\":false,\"error\":\"%s: measurement sessions are not "
			"available in this build\"}", CTL_VERSION, ctl_cmd_name(req->cmd));
		break;
	}
}

/* SIGHUP: a valid file replaces the running configuration; a bad one changes nothing */
static void reload(struct daemon *d)
{
	const char *name = d->o->config ? d->o->config : "<defaults>";

	sd_notify(0, "RELOADING=1\nSTATUS=reloading the configuration");
	if (load(d->o, &d->next) < 0) {
		log_err("%s: not reloaded; keeping the running configuration", name);
		sd_notify(0, "READY=1\nSTATUS=idle (reload failed: configuration kept)");
		return;
	}
	if (strcmp(d->next.daemon.socket, d->socket) != 0)
		log_warn("%s: [daemon] socket changed to %s: it takes effect at the next start",
			 name, d->next.daemon.socket);
	d->cfg = d->next;
	log_info("%s: configuration reloaded", name);
	sd_notify(0, "READY=1\nSTATUS=idle: waiting for a session");
}

static uint64_t now_us(void)
{
	struct timespec ts;

	clock_gettime(CLOCK_MONOTONIC, &ts);
	return (uint64_t)ts.tv_sec * 1000000u + (uint64_t)ts.tv_nsec / 1000u;
}

int daemon_main(const struct daemon_opts *opts)
{
	static struct daemon d;
	struct ctlsock *s = NULL;
	uint64_t wd_usec = 0, wd_last = 0;
	int rc;

	memset(&d, 0, sizeof(d));
	d.o = opts;
	if (load(opts, &d.cfg) < 0)
		return 2;
	snprintf(d.socket, sizeof(d.socket), "%s", d.cfg.daemon.socket);
	if (ctlsock_open(&s, d.socket, d.cfg.daemon.socket_group, on_request, &d) < 0)
		return 1;
	if (sd_watchdog_enabled(0, &wd_usec) <= 0)
		wd_usec = 0;
	log_info("listening on %s (%s, %zu channels at %.10g Hz)", d.socket, d.cfg.acq.driver,
		 d.cfg.nch, d.cfg.acq.sample_rate);
	sd_notifyf(0, "READY=1\nSTATUS=idle: waiting for a session\nMAINPID=%lu",
		   (unsigned long)getpid());

	while (!*opts->term) {
		rc = ctlsock_poll(s, DAEMON_TICK_MS);
		if (rc < 0 && rc != -EINTR) {
			log_err("control socket: %s", strerror(-rc));
			break;
		}
		if (opts->hup && *opts->hup) {
			*opts->hup = 0;
			reload(&d);
		}
		if (wd_usec && now_us() - wd_last >= wd_usec / 2) {
			sd_notify(0, "WATCHDOG=1");
			wd_last = now_us();
		}
	}
	sd_notify(0, "STOPPING=1\nSTATUS=stopping");
	log_info("stopping (signal)");
	ctlsock_close(s);
	return 0;
}
