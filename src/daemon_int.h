/*
 * daemon_int.h - what the daemon's two files share, and nothing else
 * includes: the session and the daemon's state, and the calls between
 * them.
 *
 * daemon.c runs the loop and the sessions (start, events, end, reload);
 * daemon_ctl.c answers the control requests (status, start, stop, the
 * overrides, hit, level). Both run on the loop's thread.
 */
#ifndef IMPACTD_DAEMON_INT_H
#define IMPACTD_DAEMON_INT_H

#include "cfg.h"
#include "ctlproto.h"
#include "ctlsock.h"
#include "daemon.h"
#include "log.h"
#include "persist.h"
#include "run.h"
#include "web.h"

#include <pthread.h>
#include <stdatomic.h>
#include <stdbool.h>
#include <stdint.h>
#include <stdio.h>

#define SESSION_QUEUE 64	/* hit events between two loop turns */
#define DAEMON_MONITOR_IDLE_US 3000000u	/* the idle level's device is let go this long after the last ask */
#define DAEMON_MONITOR_RETRY_US 2000000u	/* a device that failed to open is tried again after this */

/*
 * A measurement session: a run over the configured driver on its own
 * thread, which also keeps the run when the stream ends (persist.h), so
 * the loop never waits on the store. The thread writes counts and events
 * under mu; the loop reads them, broadcasts the events and ends the
 * session once the thread is done.
 */
struct session {
	bool active;
	struct cfg cfg;			/* the configuration it started with */
	struct run *run;
	pthread_t thread;
	atomic_int streamed;		/* run_execute returned: the run is being kept */
	atomic_int done;		/* the thread is done: rc and kept are final */
	int rc;				/* run_execute's, then persist_run's (1: spilled) */
	bool discarded;			/* aborted before it was kept: nothing stored */
	struct persist_result kept;	/* how the run was kept */
	atomic_int finish, abort_;	/* set by the loop, read by the session thread */
	atomic_int hurry;		/* the daemon is stopping: spill at the first failure */
	int stop_client;		/* a stop's reply waits for the run to be kept; -1: none */
	unsigned stop_serial;
	pthread_mutex_t mu;
	char wheel[CTL_MAX_TEXT], operator_[CTL_MAX_TEXT], notes[CTL_MAX_TEXT];
	int target, accepted, rejected;
	bool has_last;
	struct run_hit_event last;
	struct run_hit_event q[SESSION_QUEUE];
	int qn, lost;
	const char *device_state;	/* as the loop last saw it: armed, device_lost, ... */
	char record[CFG_PATH_MAX];	/* the session's recording, "" = none */
};

struct daemon {
	const struct daemon_opts *o;
	struct cfg cfg;		/* the running configuration */
	struct cfg next;	/* a reload is parsed here, then copied over cfg */
	char socket[CFG_PATH_MAX];	/* the socket in use (a reload does not move it) */
	struct ctlsock *s;
	struct session ss;
	int64_t last_run;	/* the last stored session's run id, 0 = none */
	pthread_mutex_t big;	/* the loop's state: the loop, the socket and the page take it */
	struct web *web;	/* the page's server, or NULL */
	char token[WEB_TOKEN_HEX + 1];	/* its actions' token */
	char token_path[CFG_PATH_MAX + 8];	/* where it is written for impactctl web, "" = none */
	struct monitor *mon;	/* the idle level, while someone asks for it, or NULL */
	uint64_t mon_asked_us;	/* when the level was last asked for (monotonic) */
	uint64_t mon_failed_us;	/* when the idle level last failed to open (0: it did not) */
	char mon_why[LOG_ERROR_MAX + 64];	/* why: said again, not retried, for a while */
	struct syncer *sync;	/* [sync] url: the push to the central store, or NULL */
};

struct monitor;

/* Monotonic microseconds. */
uint64_t daemon_int_now_us(void);
/* Stop the idle level and let its device go (before a session opens it, at a reload, at the end). */
void daemon_int_monitor_stop(struct daemon *d);
/* A session's device, as status and the device event name it. */
const char *daemon_int_device_state(const struct run_acq_live *live);
/* Start a session as req asks. 0, or a negative errno with msg [len] saying why. */
int daemon_int_session_start(struct daemon *d, const struct ctl_request *req, char *msg, size_t len);
/* Join the session's thread and end it: the stored event, the stop's reply. */
void daemon_int_session_end(struct daemon *d);
/* The control socket's handler (ctlsock_fn): one request's reply. */
void daemon_int_on_request(void *arg, struct ctlsock *s, int client, const struct ctl_request *req,
			   FILE *reply);

#endif
