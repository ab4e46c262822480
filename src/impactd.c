/*
 * impactd.c - the entry point: options, then replayed runs (batch.c: one
 * per file), or daemon mode (daemon.c) when there is no --replay.
 *
 * Replay's startup order:
 *   1. options, stderr logging   2. configuration (file, then --set)
 *   3. signals (they only set a flag)   4. pipeline   5. store   6. report
 * Exit status: 0 when every run is stored, 1 when one failed, 2 for bad
 * usage or a bad configuration, 128+N after signal N.
 */
#include "batch.h"
#include "cfg.h"
#include "daemon.h"
#include "drv.h"
#include "text.h"
#include "log.h"
#include "version.h"
#include "web.h"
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

/*
 * The version, and the parts loaded when used (mod.h): whether this
 * installation can run live sessions and serve the page. 0.
 */
static int print_version(void)
{
	bool iio = drv_load("iio") == 0, web = web_load() == 0;

	printf("impactd %s (%s)\nparts: live driver (iio) %s, web page %s\n", version_number, version_rev,
	       iio ? "ok" : "MISSING", web ? "ok" : "MISSING");
	return 0;
}

static void usage(FILE *f)
{
	fputs("usage: impactd --replay FILE|DIR [FILE|DIR]... [--jobs N] [--config F] [--db F]\n"
	      "               [--wheel ID] [--realtime] [--json] [--quiet]\n"
	      "               [--set SECTION.KEY=VALUE]... [-v]\n"
	      "       impactd [--config F] [--db F] [--socket PATH] [--set SECTION.KEY=VALUE]... [-v]\n"
	      "       impactd --check-config FILE\n"
	      "       impactd --version\n"
	      "\n"
	      "Replays recordings through the impact pipeline (detection, verdicts,\n"
	      "averaged spectra and FRFs, peaks, modes) and stores one run per file\n"
	      "(a directory: its recordings), N files at a time with --jobs N;\n"
	      "without --replay, runs in the foreground as a daemon (systemd Type=notify)\n"
	      "serving the control socket.\n", f);
}

/* The command line. */
struct args {
	const char *replay, *config, *db, *wheel, *check, *socket;
	const char *sets[64];
	size_t nsets;
	char **more;			/* further files or directories to replay */
	size_t nmore;
	int jobs;
	bool realtime, json, quiet;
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
		{ "jobs", required_argument, NULL, 'J' },
		{ "quiet", no_argument, NULL, 'q' },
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
		case 'q': a->quiet = true; break;
		case 'J': {
			char *end;
			long n = strtol(optarg, &end, 10);

			if (*optarg == '\0' || *end != '\0' || n < 1 || n > BATCH_MAX_JOBS) {
				log_err("--jobs: '%s' is not a number of files at once (1 to %d)", optarg,
					BATCH_MAX_JOBS);
				return 2;
			}
			a->jobs = (int)n;
			break;
		}
		case 'C': a->check = optarg; break;
		case 'S': a->socket = optarg; break;
		case 'v': log_set_level(LOG_LVL_DEBUG); break;
		case 'V': return print_version();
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
	if (optind < argc && a->replay == NULL) {
		log_err("unexpected argument '%s'", argv[optind]);
		usage(stderr);
		return 2;
	}
	a->more = argv + optind;	/* more files to replay */
	a->nmore = (size_t)(argc - optind);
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

/* 4. pipelines, 5. store (opened only once there is a run to write), 6. report (batch.c). */
static int replay(const struct args *a, const struct cfg *c)
{
	char *first[] = { (char *)a->replay };
	char **files = NULL, **paths;
	size_t nfiles, npaths = 1 + a->nmore;
	int rc;

	if ((paths = malloc(sizeof(*paths) * npaths)) == NULL)
		return 1;
	paths[0] = first[0];
	for (size_t i = 0; i < a->nmore; i++)
		paths[1 + i] = a->more[i];
	rc = batch_expand(paths, npaths, &files, &nfiles);
	free(paths);
	if (rc < 0)
		return 1;	/* a file that cannot be read, as one file's replay */
	{
		struct batch_opts o = {
			.files = files, .nfiles = nfiles, .jobs = a->jobs ? a->jobs : 1,
			.wheel = a->wheel, .realtime = a->realtime, .quiet = a->quiet,
			.fmt = a->json ? REPORT_JSON : REPORT_TABLE, .stop = &got_signal,
		};

		rc = batch_replay(c, &o);
	}
	batch_free(files, nfiles);
	return rc;
}

/*
 * --check-config FILE: 0 when a session can run with it, 1 when it is
 * valid but a session cannot (no file to replay, recording a replay, a
 * device that lacks a channel or the rate), 2 when it is not valid.
 */
static int check_config(const char *path, struct cfg *c)
{
	struct drv *d;
	int rc;

	if (cfg_load(c, path) < 0 || cfg_check_system(c) < 0)
		return 2;
	if (cfg_check_session(c) < 0) {
		log_err("%s: valid, but a session cannot run with it", path);
		return 1;
	}
	/* the source itself: the file's channels and rate, or the device's */
	rc = drv_open(&d, c, false);
	if (rc == 0) {
		drv_close(d);
		printf("%s: configuration is valid (checked against %s)\n", path, c->acq.file[0] &&
		       strcmp(c->acq.driver, "replay") == 0 ? c->acq.file : c->acq.uri);
		return 0;
	}
	if (strcmp(c->acq.driver, "iio") == 0 && rc != -ENODEV && rc != -EINVAL && rc != -ENOTSUP &&
	    rc != -ELIBACC) {	/* ELIBACC: the live driver is not installed (mod.h) */
		/* the device is off or away: what it has cannot be known now */
		log_warn("%s: %s could not be reached, so its channels and rate are not checked", path,
			 c->acq.uri);
		printf("%s: configuration is valid (the device was not checked)\n", path);
		return 0;
	}
	log_err("%s: valid, but a session cannot run with it", path);
	return 1;
}

int main(int argc, char **argv)
{
	struct args a = { .wheel = "" };
	static struct cfg cfg;
	int rc;

	log_init("impactd");
	if ((rc = parse(argc, argv, &a)) >= 0)
		return rc;
	if (a.check)
		return check_config(a.check, &cfg);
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
