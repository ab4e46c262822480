/*
 * daemon_ctl.c - the control requests' replies (see daemon.h): status,
 * start, stop, abort, watch, the overrides, hit and level, each through
 * the session logic of daemon.c.
 */
#include "daemon_int.h"
#include "json.h"
#include "level.h"
#include "monitor.h"
#include "log.h"
#include "view.h"

#include <errno.h>
#include <string.h>

const char *daemon_int_device_state(const struct run_acq_live *live)
{
	return !live->device_lost ? "armed" : live->device_incompatible ? "device_incompatible"
									: "device_lost";
}

static void reply_status(struct daemon *d, FILE *f)
{
	struct session *ss = &d->ss;
	struct run_acq_live live = { 0 };

	if (ss->active)
		run_get_live(ss->run, &live);
	fprintf(f, "{\"v\":%d,\"ok\":true,\"state\":\"%s\",\"session\":", CTL_VERSION,
		!ss->active ? "idle" : atomic_load(&ss->streamed) ? "storing" :
		daemon_int_device_state(&live));
	pthread_mutex_lock(&ss->mu);
	if (ss->active) {
		fputs("{\"wheel\":", f);
		json_str(f, ss->wheel);
		fprintf(f, ",\"accepted\":%d,\"rejected\":%d,\"target\":%d}", ss->accepted,
			ss->rejected, ss->target);
	} else {
		fputs("null", f);
	}
	fputs(",\"last_hit\":", f);
	if (ss->has_last) {
		fputs("{\"time_s\":", f);
		json_num(f, ss->last.time_s);
		fprintf(f, ",\"status\":\"%s\",\"reason\":",
			ss->last.verdict == VERDICT_ACCEPTED ? "accepted" : "rejected");
		json_str_or_null(f, ss->last.verdict == VERDICT_ACCEPTED ? NULL : verdict_name(ss->last.verdict));
		fputc('}', f);
	} else {
		fputs("null", f);
	}
	pthread_mutex_unlock(&ss->mu);
	fputs(",\"device\":{\"driver\":", f);
	json_str(f, d->cfg.acq.driver);
	fputs(",\"sample_rate\":", f);
	json_num(f, d->cfg.acq.sample_rate);
	fputs(",\"channels\":[", f);
	for (size_t i = 0; i < d->cfg.nch; i++) {
		fputs(i ? "," : "", f);
		json_str(f, d->cfg.ch[i].name);
	}
	fprintf(f, "],\"overruns\":%u,\"overrun_frames\":%llu,\"gaps\":%u},\"last_run\":%lld,"
		"\"config\":", live.overruns, (unsigned long long)live.overrun_frames, live.gaps,
		(long long)d->last_run);
	json_str(f, d->cfg.origin);
	fputc('}', f);
}

/* The level reply: the last second of every channel, its peak, the trigger; its source. */
static void reply_level(FILE *f, const struct cfg *c, const struct level_snapshot *ls,
			const char *source)
{
	fprintf(f, "{\"v\":%d,\"ok\":true,\"source\":\"%s\",\"seconds\":%.4g,\"points\":%zu,"
		"\"trigger\":{\"channel\":", CTL_VERSION, source, ls->seconds, ls->n);
	json_str(f, c->ch[c->trig.ch].name);
	fprintf(f, ",\"level\":%.6g},\"channels\":[", c->trig.level);
	for (size_t i = 0; i < ls->nch; i++) {
		double full = c->acq.range_v * cfg_channel_units_per_volt(&c->ch[i]);

		fputs(i ? ",{\"name\":" : "{\"name\":", f);
		json_str(f, c->ch[i].name);
		fprintf(f, ",\"unit\":\"%s\",\"full_scale\":%.6g,\"peak\":%.6g,\"peak_fraction\":%.6g",
			cfg_channel_unit(&c->ch[i]), full, ls->peak[i], ls->peak[i] / full);
		for (int k = 0; k < 2; k++) {
			fputs(k ? ",\"max\":[" : ",\"min\":[", f);
			for (size_t b = 0; b < ls->n; b++)
				fprintf(f, b ? ",%.5g" : "%.5g", (double)(k ? ls->hi[i][b] : ls->lo[i][b]));
			fputc(']', f);
		}
		fputc('}', f);
	}
	fputs("]}", f);
}

/* The idle level failed (what, why): said now and, not retried, for DAEMON_MONITOR_RETRY_US. -1. */
static int monitor_failed(struct daemon *d, const char *what, const char *why, char *msg, size_t len)
{
	snprintf(d->mon_why, sizeof(d->mon_why), "the idle level %s: %s", what, why);
	snprintf(msg, len, "%s", d->mon_why);
	d->mon_failed_us = daemon_int_now_us();
	return -1;
}

/*
 * The level: the session's while one runs, else the idle level, its device
 * opened at the first ask and let go DAEMON_MONITOR_IDLE_US after the
 * last. 0, or -1 with msg [len] saying why there is none.
 */
static int level(struct daemon *d, FILE *f, char *msg, size_t len)
{
	static struct level_snapshot ls;	/* 13 KB: the loop's own */
	char why[LOG_ERROR_MAX];

	if (d->ss.active && !atomic_load(&d->ss.done)) {
		run_get_level(d->ss.run, &ls);
		reply_level(f, &d->ss.cfg, &ls, "session");
		return 0;
	}
	if (d->ss.active) {
		snprintf(msg, len, "the session is being stored: the level is back after it");
		return -1;
	}
	if (d->mon == NULL && d->mon_failed_us &&
	    daemon_int_now_us() - d->mon_failed_us < DAEMON_MONITOR_RETRY_US) {
		snprintf(msg, len, "%s", d->mon_why);	/* not retried at every ask: logged once */
		return -1;
	}
	if (d->mon == NULL) {
		log_clear_error();
		if (monitor_start(&d->mon, &d->cfg) < 0)
			return monitor_failed(d, "cannot open the device", log_last_error(), msg, len);
		d->mon_failed_us = 0;
		log_debug("idle level: the device is read for the level");
	}
	d->mon_asked_us = daemon_int_now_us();
	if (monitor_get_level(d->mon, &ls, why, sizeof(why)) < 0) {
		daemon_int_monitor_stop(d);
		return monitor_failed(d, "cannot read the device", why, msg, len);
	}
	reply_level(f, &d->cfg, &ls, "idle");
	return 0;
}

/* The session's accepted hits so far (the session thread counts them). */
static int session_accepted(struct daemon *d)
{
	int n;

	pthread_mutex_lock(&d->ss.mu);
	n = d->ss.accepted;
	pthread_mutex_unlock(&d->ss.mu);
	return n;
}

void daemon_int_on_request(void *arg, struct ctlsock *s, int client, const struct ctl_request *req,
			   FILE *reply)
{
	struct daemon *d = arg;
	char msg[LOG_ERROR_MAX + 128];
	int64_t id;

	switch (req->cmd) {
	case CTL_STATUS:
		reply_status(d, reply);
		return;
	case CTL_WATCH:
		ctlsock_set_watch(s, client, true);
		fprintf(reply, "{\"v\":%d,\"ok\":true,\"watching\":true}", CTL_VERSION);
		return;
	case CTL_START:
		if (daemon_int_session_start(d, req, msg, sizeof(msg)) < 0)
			break;
		fprintf(reply, "{\"v\":%d,\"ok\":true,\"state\":\"armed\",\"wheel\":", CTL_VERSION);
		json_str(reply, d->ss.wheel);
		fprintf(reply, ",\"target\":%d}", d->ss.target);
		return;
	case CTL_STOP:
		if (!d->ss.active) {
			snprintf(msg, sizeof(msg), "no session is running");
			break;
		}
		if (d->ss.stop_client >= 0 || atomic_load(&d->ss.finish)) {
			snprintf(msg, sizeof(msg), "the session is stopping already");
			break;
		}
		if (!req->force && session_accepted(d) == 0) {	/* an empty run helps nobody */
			snprintf(msg, sizeof(msg), "the session has no accepted hit: nothing is stored "
				 "(stop --force stores it empty; abort discards it)");
			break;
		}
		atomic_store(&d->ss.finish, 1);
		if (client < 0) {	/* the page: the stored event tells it the run */
			fprintf(reply, "{\"v\":%d,\"ok\":true,\"state\":\"stopping\"}", CTL_VERSION);
			return;
		}
		/* the reply waits, off the loop, until the run is kept (session_end) */
		d->ss.stop_client = client;
		d->ss.stop_serial = ctlsock_hold(s, client);
		return;
	case CTL_ABORT: {
		bool discarded;

		if (!d->ss.active) {
			snprintf(msg, sizeof(msg), "no session is running");
			break;
		}
		atomic_store(&d->ss.abort_, 1);
		atomic_store(&d->ss.hurry, 1);	/* a store under way spills at its first failure */
		daemon_int_session_end(d);		/* the thread stops at once: nothing is kept */
		discarded = d->ss.discarded;
		if (!discarded) {
			snprintf(msg, sizeof(msg), "the session was being stored already: see its run");
			break;
		}
		fprintf(reply, "{\"v\":%d,\"ok\":true,\"discarded\":true}", CTL_VERSION);
		return;
	}
	case CTL_ACCEPT_LAST:
	case CTL_REJECT_LAST:
	case CTL_ACCEPT:
	case CTL_REJECT: {
		bool accept = req->cmd == CTL_ACCEPT_LAST || req->cmd == CTL_ACCEPT;
		int index = req->cmd == CTL_ACCEPT || req->cmd == CTL_REJECT ? req->index : 0;

		if (!d->ss.active || atomic_load(&d->ss.done)) {
			snprintf(msg, sizeof(msg), "no session is running");
			break;
		}
		if ((id = run_override(d->ss.run, index, accept, msg, sizeof(msg))) < 0)
			break;
		fprintf(reply, "{\"v\":%d,\"ok\":true,\"index\":%lld,\"status\":\"%s\"}", CTL_VERSION,
			(long long)id, accept ? "accepted" : "rejected");
		return;
	}
	case CTL_LEVEL:
		if (level(d, reply, msg, sizeof(msg)) < 0)
			break;
		return;
	case CTL_HIT: {
		static struct view v;	/* 120 KB: the loop's own */

		if (!d->ss.active || atomic_load(&d->ss.done)) {
			snprintf(msg, sizeof(msg), "no session is running");
			break;
		}
		if (run_view(d->ss.run, req->index, &v, msg, sizeof(msg)) < 0)
			break;
		fprintf(reply, "{\"v\":%d,\"ok\":true,", CTL_VERSION);
		view_write_json(reply, &v);
		fputc('}', reply);
		return;
	}
	default:
		snprintf(msg, sizeof(msg), "%s: unknown command", ctl_cmd_name(req->cmd));
		break;
	}
	fprintf(reply, "{\"v\":%d,\"ok\":false,\"error\":", CTL_VERSION);
	json_str(reply, msg);
	fputc('}', reply);
}

