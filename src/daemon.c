/*
 * daemon.c - impactd's daemon mode (see daemon.h).
 *
 * The loop: ctlsock_poll with a DAEMON_TICK_MS timeout, then the session's
 * queued hit events (broadcast) and its end, then the flags the signal
 * handlers set, then the watchdog. A session's run_execute has a thread of
 * its own; stop, abort and the end join it, then store from the loop.
 */
#include "daemon.h"
#include "daemon_int.h"
#include "syncer.h"

#include "cfg.h"
#include "ctlsock.h"
#include "json.h"
#include "text.h"
#include "log.h"
#include "monitor.h"
#include "persist.h"
#include "run.h"
#include "store.h"
#include "thread.h"
#include "web.h"

#include <ctype.h>
#include <errno.h>
#include <fcntl.h>
#include <math.h>
#include <pthread.h>
#include <stdatomic.h>
#include <stdbool.h>
#include <stdint.h>
#include <stdio.h>
#include <string.h>
#include <sys/stat.h>
#include <systemd/sd-daemon.h>
#include <time.h>
#include <unistd.h>

/* One event line to the control socket's watchers and the page's streams. */
static void broadcast(struct daemon *d, const char *line)
{
	ctlsock_broadcast(d->s, line);
	web_broadcast(d->web, line);
}

/* Load o->config (or the defaults) and the overrides into c. 0 or -EINVAL (logged). */
static int load(const struct daemon_opts *o, struct cfg *c)
{
	int rc = cfg_build(c, o->config, o->sets, o->nsets);

	if (rc == 0 && o->db)
		rc = cfg_put_path(c->store.db, sizeof(c->store.db), o->db, "--db");
	if (rc == 0 && o->socket)
		rc = cfg_put_path(c->daemon.socket, sizeof(c->daemon.socket), o->socket, "--socket");
	return rc < 0 ? -EINVAL : 0;
}

/* the session thread's view of each verdict */
static void session_on_hit(void *arg, const struct run_hit_event *ev)
{
	struct session *ss = arg;

	pthread_mutex_lock(&ss->mu);
	ss->accepted = ev->accepted;
	ss->rejected = ev->rejected;
	ss->last = *ev;
	ss->has_last = true;
	if (ss->qn < SESSION_QUEUE) {
		ss->q[ss->qn++] = *ev;
	} else {
		ss->lost++;
	}
	pthread_mutex_unlock(&ss->mu);
}

static void *session_main(void *arg)
{
	struct session *ss = arg;

	ss->rc = run_execute(ss->run);
	atomic_store(&ss->streamed, 1);
	if (ss->rc == 0 && !atomic_load(&ss->abort_))	/* kept here: the loop waits on nothing */
		ss->rc = persist_run(ss->run, &ss->cfg, ss->wheel, &ss->hurry, &ss->kept);
	else if (ss->rc == 0 || ss->rc == -EINTR)
		ss->discarded = true;
	atomic_store(&ss->done, 1);
	return NULL;
}

/* The request's wheel, operator and notes are fit to store, or msg [size: len] says why not. */
static int check_text(const struct ctl_request *req, char *msg, size_t len)
{
	const struct { const char *name, *s; size_t max; } t[] = {
		{ "wheel", req->wheel, TEXT_WHEEL_MAX }, { "operator", req->operator_, TEXT_NOTE_MAX },
		{ "notes", req->notes, TEXT_NOTE_MAX },
	};
	char why[96];

	for (size_t i = 0; i < sizeof(t) / sizeof(t[0]); i++)
		if (text_check(t[i].s, t[i].max, why, sizeof(why)) < 0) {
			snprintf(msg, len, "%s: %s", t[i].name, why);
			return -EINVAL;
		}
	return 0;
}

/* Start a session for req. 0, or -errno with msg [size: len] for the reply. */
int daemon_int_session_start(struct daemon *d, const struct ctl_request *req, char *msg, size_t len)
{
	struct session *ss = &d->ss;
	struct run_opts ro;
	int rc;

	if (ss->active) {
		snprintf(msg, len, "a session for wheel %.64s is running: stop or abort it first", ss->wheel);
		return -EBUSY;
	}
	if ((rc = check_text(req, msg, len)) < 0)
		return rc;
	/* a session measured into a store that cannot take it would be lost at its end */
	if ((rc = store_probe(d->cfg.store.db)) < 0) {
		snprintf(msg, len, "[store] db %.160s cannot be written (%s): no session started",
			 d->cfg.store.db, rc == -EACCES ? "read-only" : rc == -EPROTO ?
			 "not an impactd database this program can write" : rc == -EBUSY ?
			 "another program holds its write lock" : strerror(-rc));
		return rc;
	}
	ss->cfg = d->cfg;
	if (req->averages > 0)
		ss->cfg.an.averages = req->averages;
	for (int i = 0; i < CTL_SETTINGS; i++) {	/* the session's own, stored with its run */
		char set[160];

		if (req->setting[i][0] == '\0')
			continue;
		snprintf(set, sizeof(set), "%s=%s", ctl_setting_cfg[i], req->setting[i]);
		log_clear_error();
		if (cfg_set(&ss->cfg, set) < 0) {
			snprintf(msg, len, "%s: %s", ctl_setting_key[i], log_last_error());
			return -EINVAL;
		}
	}
	snprintf(ss->wheel, sizeof(ss->wheel), "%s", req->wheel);
	snprintf(ss->operator_, sizeof(ss->operator_), "%s", req->operator_);
	snprintf(ss->notes, sizeof(ss->notes), "%s", req->notes);
	ss->target = ss->cfg.an.averages;
	ss->accepted = ss->rejected = ss->qn = ss->lost = 0;
	ss->has_last = false;
	ss->device_state = "armed";
	atomic_store(&ss->finish, 0);
	atomic_store(&ss->abort_, 0);
	atomic_store(&ss->streamed, 0);
	atomic_store(&ss->hurry, 0);
	ss->stop_client = -1;
	ss->discarded = false;
	memset(&ss->kept, 0, sizeof(ss->kept));
	ss->record[0] = '\0';
	if (ss->cfg.daemon.record) {
		if (mkdir(ss->cfg.daemon.record_dir, 0750) != 0 && errno != EEXIST) {
			int err = errno;

			snprintf(msg, len, "[daemon] record_dir %.160s: %s", ss->cfg.daemon.record_dir,
				 strerror(err));
			return -err;
		}
		if (persist_path(&ss->cfg, ss->wheel, ".flac", ss->record, sizeof(ss->record)) < 0) {
			snprintf(msg, len, "[daemon] record_dir: no room for a recording's name");
			return -ENAMETOOLONG;
		}
	}
	atomic_store(&ss->done, 0);
	ro = (struct run_opts){
		.wheel = ss->wheel, .operator_ = ss->operator_, .notes = ss->notes, .realtime = strcmp(ss->cfg.acq.driver, "replay") == 0,
		.stop = &ss->abort_, .finish = &ss->finish, .stop_at_target = ss->target > 0,
		.on_hit = session_on_hit, .on_hit_arg = ss, .record = ss->record[0] ? ss->record : NULL,
		.overrides = true,
	};
	daemon_int_monitor_stop(d);	/* the session opens the device */
	log_clear_error();
	if ((rc = run_create(&ss->run, &ss->cfg, &ro)) < 0) {
		const char *why = log_last_error();

		snprintf(msg, len, "cannot start the acquisition%s: %s", ss->record[0] ?
			 " or its recording" : "", why[0] ? why : strerror(-rc));
		return rc;
	}
	if (thread_start(&ss->thread, session_main, ss) < 0) {
		run_destroy(ss->run);
		snprintf(msg, len, "cannot start the session thread");
		return -EAGAIN;
	}
	ss->active = true;
	log_info("session started: wheel %s, operator %s, target %d accepted hits%s%s", ss->wheel,
		 req->operator_[0] ? req->operator_ : "-", ss->target,
		 ss->record[0] ? "; recording to " : "", ss->record);
	sd_notifyf(0, "STATUS=armed: wheel %s, 0/%d accepted", ss->wheel, ss->target);
	return 0;
}

/* Broadcast the hit events the session thread queued, and a change of the device. */
static void session_events(struct daemon *d)
{
	struct session *ss = &d->ss;
	struct run_acq_live live;
	char line[1600];

	run_get_live(ss->run, &live);
	if (strcmp(daemon_int_device_state(&live), ss->device_state) != 0) {
		FILE *f = fmemopen(line, sizeof(line), "w");

		ss->device_state = daemon_int_device_state(&live);
		if (f) {	/* a lost device's own message: the driver's, not "see the log" */
			fprintf(f, "{\"v\":%d,\"event\":\"device\",\"state\":\"%s\",\"gaps\":%u",
				CTL_VERSION, ss->device_state, live.gaps);
			if (live.why[0]) {
				fputs(",\"message\":", f);
				json_str(f, live.why);
			}
			fputc('}', f);
			if (fclose(f) == 0)
				broadcast(d, line);
		}
		sd_notifyf(0, "STATUS=%s: wheel %s, %d/%d accepted", !live.device_lost ? "armed" :
			   live.device_incompatible ? "device incompatible, retrying" :
			   "device lost, reconnecting", ss->wheel, ss->accepted, ss->target);
	}

	pthread_mutex_lock(&ss->mu);
	for (int i = 0; i < ss->qn; i++) {
		const struct run_hit_event *ev = &ss->q[i];

		const char *reason = ev->verdict == VERDICT_ACCEPTED ? NULL : verdict_name(ev->verdict);
		FILE *f = fmemopen(line, sizeof(line), "w");

		if (f == NULL)
			continue;
		fprintf(f, "{\"v\":%d,\"event\":\"%s\",\"index\":%d,", CTL_VERSION,
			ev->override ? "override" : "hit", ev->index);
		if (!ev->override)
			fprintf(f, "\"time_s\":%.6f,", ev->time_s);
		fprintf(f, "\"status\":\"%s\",\"reason\":", reason ? "rejected" : "accepted");
		json_str_or_null(f, reason);
		if (ev->override)
			fputs(",\"overrode\":", f), json_str_or_null(f, verdict_name(ev->overrode));
		fprintf(f, ",\"accepted\":%d,\"rejected\":%d,\"target\":%d}", ev->accepted,
			ev->rejected, ss->target);
		fputc('\0', f);
		fclose(f);
		line[sizeof(line) - 1] = '\0';
		broadcast(d, line);
	}
	if (ss->qn)
		sd_notifyf(0, "STATUS=armed: wheel %s, %d/%d accepted, %d rejected", ss->wheel,
			   ss->accepted, ss->target, ss->rejected);
	ss->qn = 0;
	pthread_mutex_unlock(&ss->mu);
}

/* The stored event (or spilled, failed, discarded) into line [size: len], as JSON. */
static void end_event(const struct session *ss, const char *recorded, char *line, size_t len)
{
	FILE *f = fmemopen(line, len, "w");

	if (f == NULL)
		return;
	if (ss->discarded) {
		fprintf(f, "{\"v\":%d,\"event\":\"discarded\"", CTL_VERSION);
	} else if (ss->rc == 0) {
		fprintf(f, "{\"v\":%d,\"event\":\"stored\",\"run_id\":%lld", CTL_VERSION,
			(long long)ss->kept.run_id);
		if (recorded[0])
			fputs(",\"recording\":", f), json_str(f, recorded);
	} else if (ss->rc == 1) {
		fprintf(f, "{\"v\":%d,\"event\":\"spilled\",\"path\":", CTL_VERSION);
		json_str(f, ss->kept.spilled);
		fprintf(f, ",\"run_id\":%lld,\"error\":", (long long)ss->kept.run_id);
		json_str(f, strerror(-ss->kept.store_rc));
	} else {
		fprintf(f, "{\"v\":%d,\"event\":\"failed\",\"error\":", CTL_VERSION);
		json_str(f, strerror(-ss->rc));
	}
	fputs("}", f);
	fputc('\0', f);
	fclose(f);
	line[len - 1] = '\0';
}

/* The reply a stop waited for: the run's id, or why it is not in the store. */
static void stop_reply(struct daemon *d, char *line, size_t len)
{
	struct session *ss = &d->ss;
	FILE *f = fmemopen(line, len, "w");

	if (f == NULL)
		return;
	if (ss->rc == 0 && !ss->discarded) {
		fprintf(f, "{\"v\":%d,\"ok\":true,\"run_id\":%lld}", CTL_VERSION,
			(long long)ss->kept.run_id);
	} else {
		char msg[CFG_PATH_MAX + 160];

		if (ss->discarded)
			snprintf(msg, sizeof(msg), "the session was aborted: nothing stored");
		else if (ss->rc == 1)
			snprintf(msg, sizeof(msg), "the store did not take the session (%s): it is kept in "
				 "%s", strerror(-ss->kept.store_rc), ss->kept.spilled);
		else
			snprintf(msg, sizeof(msg), "the session failed (%s): nothing stored",
				 strerror(-ss->rc));
		fprintf(f, "{\"v\":%d,\"ok\":false,\"error\":", CTL_VERSION);
		json_str(f, msg);
		fputc('}', f);
	}
	fputc('\0', f);
	fclose(f);
	line[len - 1] = '\0';
}

/* End the session, its thread done (or made to be): say how, and free it. */
void daemon_int_session_end(struct daemon *d)
{
	struct session *ss = &d->ss;
	struct run_result res = { 0 };
	char line[2 * CFG_PATH_MAX + 160], recorded[CFG_PATH_MAX];

	pthread_join(ss->thread, NULL);
	session_events(d);
	run_get_result(ss->run, &res);
	snprintf(recorded, sizeof(recorded), "%s", res.recording);	/* borrowed from the run */
	if (ss->discarded) {
		log_info("session discarded: wheel %s", ss->wheel);
	} else if (ss->rc == 0) {
		d->last_run = ss->kept.run_id;
		syncer_kick(d->sync);
		log_info("session stored as run %lld: wheel %s, %d accepted, %d rejected",
			 (long long)ss->kept.run_id, ss->wheel, res.accepted, res.rejected);
		log_info("%d hits judged; from a complete record to its verdict and the updated "
			 "averages: mean %.2f ms, max %.2f ms", res.hits, res.hit_ms_mean, res.hit_ms_max);
	} else if (ss->rc < 0) {
		log_err("session for wheel %s failed: %s; nothing stored", ss->wheel, strerror(-ss->rc));
	}
	end_event(ss, recorded, line, sizeof(line));
	broadcast(d, line);
	if (ss->stop_client >= 0) {
		stop_reply(d, line, sizeof(line));
		ctlsock_reply_held(d->s, ss->stop_client, ss->stop_serial, line);
		ss->stop_client = -1;
	}
	run_destroy(ss->run);
	ss->run = NULL;
	ss->active = false;
	sd_notify(0, "STATUS=idle: waiting for a session");
}

/* SIGHUP: a valid file replaces the running configuration; a bad one changes nothing */
/*
 * [sync] url: the push of the stored runs to the central store, started,
 * or started again when the store, the URL or the stand changed.
 */
static void sync_start(struct daemon *d, const struct cfg *was)
{
	char stand[64];

	if (d->sync && was && strcmp(was->sync.url, d->cfg.sync.url) == 0 &&
	    strcmp(was->store.db, d->cfg.store.db) == 0 && strcmp(was->store.stand, d->cfg.store.stand) == 0)
		return;
	syncer_destroy(d->sync);
	d->sync = NULL;
	if (d->cfg.sync.url[0] == '\0')
		return;
	snprintf(stand, sizeof(stand), "%s", d->cfg.store.stand);
	if (stand[0] == '\0' && gethostname(stand, sizeof(stand)) != 0)
		stand[0] = '\0';
	stand[sizeof(stand) - 1] = '\0';
	if (syncer_create(&d->sync, d->cfg.store.db, d->cfg.sync.url, stand) < 0)
		log_err("sync: cannot start the push to the central store; impactctl sync pushes by hand");
}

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
	daemon_int_monitor_stop(d);	/* the next ask opens the device as configured now */
	{
		static struct cfg was;

		was = d->cfg;
		d->cfg = d->next;
		sync_start(d, &was);
	}
	log_info("%s: configuration reloaded", name);
	sd_notify(0, "READY=1\nSTATUS=idle: waiting for a session");
}

/* A socket request under the daemon's lock: the page's requests take it too. */
static void locked_request(void *arg, struct ctlsock *s, int client, const struct ctl_request *req,
			   FILE *reply)
{
	struct daemon *d = arg;

	pthread_mutex_lock(&d->big);
	daemon_int_on_request(arg, s, client, req, reply);
	pthread_mutex_unlock(&d->big);
}

/* A request from the page (web.h calls it under the lock). */
static void web_request(void *arg, const struct ctl_request *req, FILE *reply)
{
	struct daemon *d = arg;

	daemon_int_on_request(d, d->s, -1, req, reply);
}

/*
 * [daemon] http: the page's server, and its address with the actions'
 * token in SOCKET.web (mode 0640, the socket's group), which impactctl web
 * prints. A server that cannot start is said, and the daemon goes on
 * without it.
 */
static void web_start(struct daemon *d)
{
	struct web_params p = {
		.listen = d->cfg.daemon.http, .www = d->cfg.daemon.www, .token = d->token,
		.fn = web_request, .arg = d, .lock = &d->big,
	};
	char tmp[CFG_PATH_MAX + 16];
	FILE *f;
	int fd;

	if (strcmp(d->cfg.daemon.http, "off") == 0 || web_make_token(d->token) < 0 ||
	    web_open(&d->web, &p) < 0)
		return;
	snprintf(d->token_path, sizeof(d->token_path), "%s.web", d->socket);
	snprintf(tmp, sizeof(tmp), "%s.tmp", d->token_path);
	if ((fd = open(tmp, O_WRONLY | O_CREAT | O_TRUNC | O_CLOEXEC, 0640)) < 0 ||
	    (f = fdopen(fd, "w")) == NULL) {
		log_err("%s: %s: the page's token is not written", tmp, strerror(errno));
		if (fd >= 0)
			close(fd);
		return;
	}
	if (fchown(fd, (uid_t)-1, ctlsock_get_gid(d->s)) != 0 && ctlsock_get_gid(d->s) != (gid_t)-1)
		log_warn("%s: cannot give it the socket's group: %s", tmp, strerror(errno));
	fprintf(f, "http://%.*s:%d/\n%s\n", (int)strcspn(d->cfg.daemon.http, ":"), d->cfg.daemon.http,
		web_get_port(d->web), d->token);
	if (fclose(f) != 0 || rename(tmp, d->token_path) != 0) {
		log_err("%s: the page's token is not written", d->token_path);
		unlink(tmp);
		return;
	}
	log_info("serving the page on http://%.*s:%d/", (int)strcspn(d->cfg.daemon.http, ":"),
		 d->cfg.daemon.http, web_get_port(d->web));
}

static void web_stop(struct daemon *d)
{
	web_close(d->web);
	d->web = NULL;
	if (d->token_path[0])
		unlink(d->token_path);
}

uint64_t daemon_int_now_us(void)
{
	struct timespec ts;

	clock_gettime(CLOCK_MONOTONIC, &ts);
	return (uint64_t)ts.tv_sec * 1000000u + (uint64_t)ts.tv_nsec / 1000u;
}

void daemon_int_monitor_stop(struct daemon *d)
{
	if (d->mon)
		log_debug("idle level: the device is let go");
	monitor_stop(d->mon);
	d->mon = NULL;
}

int daemon_main(const struct daemon_opts *opts)
{
	static struct daemon d;
	struct ctlsock *s = NULL;
	uint64_t wd_usec = 0, wd_last = 0;
	int rc;

	memset(&d, 0, sizeof(d));
	d.o = opts;
	pthread_mutex_init(&d.ss.mu, NULL);
	if (load(opts, &d.cfg) < 0)
		return 2;
	snprintf(d.socket, sizeof(d.socket), "%s", d.cfg.daemon.socket);
	pthread_mutex_init(&d.big, NULL);
	if (ctlsock_open(&s, d.socket, d.cfg.daemon.socket_group, locked_request, &d) < 0)
		return 1;
	d.s = s;
	web_start(&d);
	sync_start(&d, NULL);
	if (sd_watchdog_enabled(0, &wd_usec) <= 0)
		wd_usec = 0;
	log_info("listening on %s (%s, %zu channels at %.10g Hz)", d.socket, d.cfg.acq.driver,
		 d.cfg.nch, d.cfg.acq.sample_rate);
	sd_notifyf(0, "READY=1\nSTATUS=idle: waiting for a session\nMAINPID=%lu",
		   (unsigned long)getpid());

	while (!atomic_load(opts->term)) {
		rc = ctlsock_poll(s, DAEMON_TICK_MS);	/* its handler takes the lock */
		if (rc < 0 && rc != -EINTR) {
			log_err("control socket: %s", strerror(-rc));
			break;
		}
		pthread_mutex_lock(&d.big);
		if (d.ss.active) {
			session_events(&d);
			if (atomic_load(&d.ss.done))	/* kept, or failed, or discarded */
				daemon_int_session_end(&d);
		}
		if (d.mon && daemon_int_now_us() - d.mon_asked_us > DAEMON_MONITOR_IDLE_US)
			daemon_int_monitor_stop(&d);	/* nobody looks at the idle level */
		if (opts->hup && atomic_exchange(opts->hup, 0))
			reload(&d);
		pthread_mutex_unlock(&d.big);
		if (wd_usec && daemon_int_now_us() - wd_last >= wd_usec / 2) {
			sd_notify(0, "WATCHDOG=1");
			wd_last = daemon_int_now_us();
		}
	}
	sd_notify(0, "STOPPING=1\nSTATUS=stopping");
	log_info("stopping (signal)");
	web_stop(&d);		/* no request from the page while the session ends */
	daemon_int_monitor_stop(&d);
	if (d.ss.active) {	/* [daemon] store_on_term: keep what the session has, or not */
		if (d.cfg.daemon.store_on_term)
			atomic_store(&d.ss.finish, 1);
		else
			atomic_store(&d.ss.abort_, 1);
		atomic_store(&d.ss.hurry, 1);	/* a store that fails now spills at once */
		daemon_int_session_end(&d);
	}
	syncer_destroy(d.sync);	/* a push under way finishes; what is left goes at the next start */
	ctlsock_close(s);
	pthread_mutex_destroy(&d.big);
	return 0;
}
