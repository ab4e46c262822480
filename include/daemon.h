/*
 * daemon.h - impactd's daemon mode: configuration, control socket,
 * systemd notification and signals, and measurement sessions.
 *
 * daemon_main loads the configuration, opens the control socket, tells
 * systemd it is ready (sd_notify READY=1, STATUS=, the watchdog when
 * WatchdogSec= asks for it) and serves requests until SIGTERM or SIGINT.
 * SIGHUP reloads the configuration, but only a valid one: a bad file keeps
 * the running configuration and logs why. A session (start) is one run
 * over the configured driver (a device through libiio, or replay paced in
 * real time) on its own thread; it ends at its target, on stop (stored) or
 * abort (discarded), and on SIGTERM as [daemon] store_on_term says. The
 * technician may override the last verdict (accept-last, reject-last);
 * status says device_lost while the driver reconnects; with [daemon]
 * record the session is recorded to record_dir. Watchers get one line per
 * hit, override and device change, and one when the session ends. It does
 * not analyse anything itself (run.h) or parse requests (ctlproto.h).
 *
 * Threads: daemon_main runs on the main thread, the only one that takes
 * signals (every worker blocks them, thread.h); the session runs on a
 * thread of its own, told to finish or abort through atomic flags.
 *
 * Invariant: signal handlers only set the flags it is given; all work
 * but the session's happens in its loop, which wakes at least every
 * DAEMON_TICK_MS; a session's run is stored whole or not at all.
 */
#ifndef IMPACTD_DAEMON_H
#define IMPACTD_DAEMON_H

#include <stdatomic.h>
#include <stddef.h>

#define DAEMON_TICK_MS 250

struct daemon_opts {
	const char *config;		/* configuration file (borrowed); NULL = defaults */
	const char *const *sets;	/* --set overrides, applied after every (re)load */
	size_t nsets;
	const char *db;			/* --db: overrides [store] db; may be NULL */
	const char *socket;		/* --socket: overrides [daemon] socket; may be NULL */
	atomic_int *term;		/* set by SIGTERM/SIGINT: leave the loop */
	atomic_int *hup;		/* set by SIGHUP: reload; cleared here */
};

/*
 * Run the daemon until *opts->term is set. Returns 0 on a clean stop, 2
 * when the configuration given at start is bad, 1 when the socket cannot
 * be made (each logged): the process's exit status.
 */
int daemon_main(const struct daemon_opts *opts);

#endif
