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
#include "text.h"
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

/* The command line. */
struct args {
	const char *replay, *config, *db, *wheel, *check, *socket;
	const char *sets[64];
	size_t nsets;
	bool realtime, json;
};

/* Parse the options into a. Returns -1 to go on, else the exit status. */
static int parse(int argc, char **argv, struct args *a)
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
	int opt;

	while ((opt = getopt_long(argc, argv, "vh", opts, NULL)) != -1) {
		switch (opt) {
		case 'r': a->replay = optarg; break;
		case 'c': a->config = optarg; break;
		case 'd': a->db = optarg; break;
		case 'w': {
			char why[96];

			if (text_check(optarg, TEXT_WHEEL_MAX, why, sizeof(why)) < 0) {
				log_err("--wheel: %s", why);
				return 2;
			}
			a->wheel = optarg;
			break;
		}
		case 'R': a->realtime = true; break;
		case 'j': a->json = true; break;
		case 'C': a->check = optarg; break;
		case 'S': a->socket = optarg; break;
		case 'v': log_set_level(LOG_LVL_DEBUG); break;
		case 'V': printf("impactd %s (%s)\n", version_number, version_rev); return 0;
		case 'h': usage(stdout); return 0;
		case 's':
			if (a->nsets == sizeof(a->sets) / sizeof(a->sets[0])) {
				log_err("too many --set options");
				return 2;
			}
			a->sets[a->nsets++] = optarg;
			break;
		default: usage(stderr); return 2;
		}
	}
	if (optind < argc) {
		log_err("unexpected argument '%s'", argv[optind]);
		usage(stderr);
		return 2;
	}
	return -1;
}

/* 2. the replay's configuration: the file or the defaults, the --set, the paths. 0 or -1. */
static int configure(const struct args *a, struct cfg *c)
{
	if (cfg_build(c, a->config, a->sets, a->nsets) < 0)
		return -1;
	snprintf(c->acq.driver, sizeof(c->acq.driver), "replay");
	if (cfg_put_path(c->acq.file, sizeof(c->acq.file), a->replay, "--replay") < 0 ||
	    (a->db && cfg_put_path(c->store.db, sizeof(c->store.db), a->db, "--db") < 0))
		return -1;
	return 0;
}

/* 4. pipeline, 5. store (opened only once there is a run to write), 6. report. */
static int replay(const struct args *a, const struct cfg *c)
{
	struct run_opts ro = { .wheel = a->wheel, .realtime = a->realtime, .stop = &got_signal };
	struct store *st = NULL;
	struct run *run = NULL;
	struct run_result res;
	int rc;

	if ((rc = run_create(&run, c, &ro)) < 0)
		return 1;
	rc = run_execute(run);
	if (rc == 0 && (rc = store_open(&st, c->store.db, STORE_RW)) == 0)
		rc = run_store(run, st);
	run_get_result(run, &res);
	run_destroy(run);
	if (rc == -EINTR) {
		log_err("interrupted by signal %d: nothing stored", atomic_load(&got_signal));
		store_close(st);
		return 128 + atomic_load(&got_signal);
	}
	if (rc < 0) {
		log_err("%s: run not stored", a->replay);
		store_close(st);
		return 1;
	}
	log_info("%d hits judged; from a complete record to its verdict and the updated "
		 "averages: mean %.2f ms, max %.2f ms", res.hits, res.hit_ms_mean, res.hit_ms_max);
	rc = report_summary(st, res.run_id, a->json ? REPORT_JSON : REPORT_TABLE, stdout);
	store_close(st);
	return rc < 0 ? 1 : 0;
}

int main(int argc, char **argv)
{
	struct args a = { .wheel = "" };
	static struct cfg cfg;
	int rc;

	log_init("impactd");
	if ((rc = parse(argc, argv, &a)) >= 0)
		return rc;
	if (a.check) {
		if (cfg_load(&cfg, a.check) < 0 || cfg_check_system(&cfg) < 0)
			return 2;
		printf("%s: configuration is valid\n", a.check);
		return 0;
	}
	if (a.replay == NULL) {
		struct daemon_opts d = { .config = a.config, .sets = a.sets, .nsets = a.nsets,
					 .db = a.db, .socket = a.socket, .term = &got_signal,
					 .hup = &got_hup };

		install_signals(true);
		return daemon_main(&d);
	}
	if (a.socket) {
		log_err("--socket is for daemon mode (without --replay)");
		return 2;
	}
	if (configure(&a, &cfg) < 0)
		return 2;
	install_signals(false);	/* 3. signals: only set a flag; the pipeline polls it */
	return replay(&a, &cfg);
}
