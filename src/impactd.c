/*
 * impactd.c - the entry point: options, then one replayed run, or daemon
 * mode (daemon.c) when there is no --replay.
 *
 * Replay's startup order:
 *   1. options, stderr logging   2. configuration (file, then --set)
 *   3. signals (they only set a flag)   4. pipeline   5. store   6. report
 * Exit status: 0 when the run is stored, 1 when it failed, 2 for bad usage
 * or a bad configuration, 128+N after signal N.
 */
#include "cfg.h"
#include "daemon.h"
#include "log.h"
#include "version.h"
#include "report.h"
#include "run.h"
#include "store.h"

#include <errno.h>
#include <getopt.h>
#include <signal.h>
#include <stdatomic.h>
#include <stdbool.h>
#include <stdio.h>
#include <stdlib.h>
#include <string.h>

/* lock-free atomics: safe to set from a handler, to read from any thread */
static atomic_int got_signal, got_hup;

static void on_signal(int sig)
{
	if (sig == SIGHUP)
		atomic_store(&got_hup, 1);
	else
		atomic_store(&got_signal, sig);
}

/* SIGINT, SIGTERM (and SIGHUP, in daemon mode) only set flags; SIGPIPE is ignored. */
static void install_signals(bool hup)
{
	struct sigaction sa;

	memset(&sa, 0, sizeof(sa));
	sa.sa_handler = on_signal;
	sigemptyset(&sa.sa_mask);
	sigaction(SIGINT, &sa, NULL);
	sigaction(SIGTERM, &sa, NULL);
	if (hup)
		sigaction(SIGHUP, &sa, NULL);
	signal(SIGPIPE, SIG_IGN);
}

static void usage(FILE *f)
{
	fputs("usage: impactd --replay FILE [--config F] [--db F] [--wheel ID] [--realtime]\n"
	      "               [--json] [--set SECTION.KEY=VALUE]... [-v]\n"
	      "       impactd [--config F] [--db F] [--socket PATH] [--set SECTION.KEY=VALUE]... [-v]\n"
	      "       impactd --check-config FILE\n"
	      "       impactd --version\n"
	      "\n"
	      "Replays a recording through the impact pipeline (detection, verdicts,\n"
	      "averaged spectra and FRFs, peaks) and stores the run in the database;\n"
	      "without --replay, runs in the foreground as a daemon (systemd Type=notify)\n"
	      "serving the control socket.\n", f);
}

int main(int argc, char **argv)
{
	static const struct option opts[] = {
		{ "replay", required_argument, NULL, 'r' },
		{ "config", required_argument, NULL, 'c' },
		{ "db", required_argument, NULL, 'd' },
		{ "wheel", required_argument, NULL, 'w' },
		{ "realtime", no_argument, NULL, 'R' },
		{ "json", no_argument, NULL, 'j' },
		{ "set", required_argument, NULL, 's' },
		{ "check-config", required_argument, NULL, 'C' },
		{ "socket", required_argument, NULL, 'S' },
		{ "verbose", no_argument, NULL, 'v' },
		{ "version", no_argument, NULL, 'V' },
		{ "help", no_argument, NULL, 'h' },
		{ 0 }
	};
	const char *replay = NULL, *config = NULL, *db = NULL, *wheel = "", *check = NULL;
	const char *sock = NULL;
	const char *sets[64];
	size_t nsets = 0;
	bool realtime = false, json = false;
	static struct cfg cfg;
	struct store *st = NULL;
	struct run *run = NULL;
	struct run_result res;
	struct run_opts ro;
	int opt, rc;

	log_init("impactd");
	while ((opt = getopt_long(argc, argv, "vh", opts, NULL)) != -1) {
		switch (opt) {
		case 'r': replay = optarg; break;
		case 'c': config = optarg; break;
		case 'd': db = optarg; break;
		case 'w': wheel = optarg; break;
		case 'R': realtime = true; break;
		case 'j': json = true; break;
		case 'C': check = optarg; break;
		case 'S': sock = optarg; break;
		case 'v': log_set_level(LOG_LVL_DEBUG); break;
		case 'V': printf("impactd %s (%s)\n", version_number, version_rev); return 0;
		case 'h': usage(stdout); return 0;
		case 's':
			if (nsets == sizeof(sets) / sizeof(sets[0])) {
				log_err("too many --set options");
				return 2;
			}
			sets[nsets++] = optarg;
			break;
		default: usage(stderr); return 2;
		}
	}
	if (optind < argc) {
		log_err("unexpected argument '%s'", argv[optind]);
		usage(stderr);
		return 2;
	}

	/* 2. configuration */
	if (check) {
		if (cfg_load(&cfg, check) < 0)
			return 2;
		printf("%s: configuration is valid\n", check);
		return 0;
	}
	if (replay == NULL) {
		struct daemon_opts d = { .config = config, .sets = sets, .nsets = nsets, .db = db,
					 .socket = sock, .term = &got_signal, .hup = &got_hup };

		install_signals(true);
		return daemon_main(&d);
	}
	if (sock) {
		log_err("--socket is for daemon mode (without --replay)");
		return 2;
	}
	rc = config ? cfg_load(&cfg, config) : cfg_defaults(&cfg);
	for (size_t i = 0; rc == 0 && i < nsets; i++)
		rc = cfg_set(&cfg, sets[i]);
	if (rc < 0)
		return 2;
	snprintf(cfg.acq.driver, sizeof(cfg.acq.driver), "replay");
	if (strlen(replay) >= sizeof(cfg.acq.file)) {
		log_err("%s: path too long", replay);
		return 2;
	}
	snprintf(cfg.acq.file, sizeof(cfg.acq.file), "%s", replay);
	if (db && strlen(db) >= sizeof(cfg.store.db)) {
		log_err("%s: path too long", db);
		return 2;
	}
	if (db)
		snprintf(cfg.store.db, sizeof(cfg.store.db), "%s", db);

	/* 3. signals: only set a flag; the pipeline polls it */
	install_signals(false);

	/* 4. pipeline, 5. store: opened only once there is a run to write */
	ro = (struct run_opts){ .wheel = wheel, .realtime = realtime, .stop = &got_signal };
	if ((rc = run_create(&run, &cfg, &ro)) < 0)
		return 1;
	rc = run_execute(run);
	if (rc == 0 && (rc = store_open(&st, cfg.store.db, STORE_RW)) == 0)
		rc = run_store(run, st);
	run_get_result(run, &res);
	run_destroy(run);
	if (rc == -EINTR) {
		log_err("interrupted by signal %d: nothing stored", atomic_load(&got_signal));
		store_close(st);
		return 128 + atomic_load(&got_signal);
	}
	if (rc < 0) {
		log_err("%s: run not stored", replay);
		store_close(st);
		return 1;
	}

	log_info("%d hits judged; from a complete record to its verdict and the updated "
		 "averages: mean %.2f ms, max %.2f ms", res.hits, res.hit_ms_mean, res.hit_ms_max);

	/* 6. report */
	rc = report_summary(st, res.run_id, json ? REPORT_JSON : REPORT_TABLE, stdout);
	store_close(st);
	return rc < 0 ? 1 : 0;
}
