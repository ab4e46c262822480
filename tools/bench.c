/*
 * bench.c - `make bench`: replay speed and memory.
 *
 *   bench BUILD_DIR
 *
 * The replay (bench_replay.c): 1, 10 and 60-minute 2-channel FLACs and a
 * 16-channel WAV, in the default configuration, into a new database and
 * an existing one, each round against a bare single-thread decode.
 * Targets: 10 and 60 minutes <= 1.0 x the decode, 16 channels <= 1.5 x,
 * peak RSS <= 32 MiB throughout; bytes per hit reported.
 *
 * The live path (issue targets for the daemon): on 4 channels at 51.2 kHz
 * (hammer + 3 accelerometers, so the FRFs are computed too), the time from
 * a complete hit record to its verdict and the updated averages, as impactd
 * measures and logs it: max <= 10 ms. And the CPU of a real-time-paced
 * replay of a 4-channel stream without a hit (armed and waiting; it decodes
 * FLAC too, which a live device spares): <= 5 % of one core.
 *
 * The modal fit (bench_fit.c): the time a run's fit takes at 2 and 4
 * channels, block 16384, with and without a hammer: <= 100 ms at 2.
 *
 * And no sample lost in a 10-minute session paced in real time: the daemon
 * on the libiio driver, reading tests/fake_iiod.py, which streams the
 * 4-channel minute in a loop at 51.2 kHz through the iiod protocol; after
 * BENCH_LIVE_SECONDS (600) the session is stopped and stored. Met when the
 * run holds no gap, status never showed an overrun or a lost device, the
 * frames processed keep up with the wall clock, and every hit the loop
 * holds was found. The session's own per-hit latency (which includes the
 * copies accept-last and reject-last need) is held to the 10 ms too.
 */
#include <errno.h>
#include <sys/un.h>
#include <sys/socket.h>
#include <poll.h>
#include <dirent.h>
#include <signal.h>
#include <spawn.h>
#include <stdio.h>
#include <stdlib.h>
#include <string.h>
#include <sys/resource.h>
#include <sys/stat.h>
#include <sys/wait.h>
#include <time.h>
#include <unistd.h>
#include <fcntl.h>
#include <sndfile.h>
#include <sqlite3.h>

#include "bench_central.h"
#include "bench_fit.h"
#include "bench_page.h"
#include "bench_replay.h"
#include "bench_util.h"

extern char **environ;

/* 4 channels at 51.2 kHz: hammer + 3 accelerometers; a hit every 2 s when hits */
/* The per-hit latency impactd logged into err_path: *mean and *max [ms]; exits if absent. */
static void read_latency(const char *err_path, double *mean, double *max)
{
	char *text = NULL, *at;
	size_t len = 0;
	FILE *f = fopen(err_path, "r");

	if (f == NULL || getdelim(&text, &len, '\0', f) < 0 ||
	    (at = strstr(text, "updated averages: mean ")) == NULL ||
	    sscanf(at, "updated averages: mean %lf ms, max %lf ms", mean, max) != 2) {
		fprintf(stderr, "bench: no latency line in %s\n", err_path);
		exit(1);
	}
	fclose(f);
	free(text);
}

static void make_spec4(const char *path, const char *conf, const char *out, double seconds, int hits)
{
	static const char chans[] = "[channel force]\nindex = 0\nsensitivity_mv_n = 2.25\n"
		"[channel radial]\nindex = 1\nsensitivity_mv_g = 10\n"
		"[channel axial]\nindex = 2\nsensitivity_mv_g = 10\n"
		"[channel lateral]\nindex = 3\nsensitivity_mv_g = 10\n";
	FILE *f = fopen(path, "w"), *c = fopen(conf, "w");
	int n = 0;

	if (f == NULL || c == NULL) {
		perror(path);
		exit(1);
	}
	fprintf(c, "[acquisition]\nsample_rate = 51200\nrange_v = 5\n%s"
		   "[trigger]\nlevel = 50\n[analysis]\nblock = 32768\n", chans);
	fclose(c);
	fprintf(f, "[fixture]\noutput = %s\nformat = flac24\nsample_rate = 51200\n"
		   "duration = %g\nrange_v = 5\nnoise_v = 0.0002\nseed = 9\n%s", out, seconds, chans);
	static const double fm[] = { 392, 1150, 1262, 1805, 2180, 2317, 2922, 3394 };
	for (int m = 0; m < 8; m++)
		fprintf(f, "[mode m%d]\nfrequency = %g\ndamping = 0.003\nradial = %g\naxial = %g\n"
			   "lateral = %g\n", m, fm[m], m % 2 ? 0.02 : 0.006, m % 2 ? 0.006 : 0.02, 0.01);
	for (double t = 1.0; hits && t < seconds - 1.0; t += 2.0) {
		n++;
		fprintf(f, "[hit %d]\ntime = %g\nforce = %g\n", n, t, 1200.0 + 50.0 * (n % 8));
	}
	fclose(f);
}

/* Three replays of file with conf into db: the per-hit latency's mean and worst [ms]. */
static void replay_latency(const char *exe, const char *file, const char *conf, const char *db,
			   const char *err, double *mean, double *worst)
{
	double cpu;

	*mean = *worst = 0;
	for (int rep = 0; rep < 3; rep++) {
		char *r[] = { (char *)exe, "--replay", (char *)file, "--config", (char *)conf, "--db",
			      (char *)db, NULL };
		double m, x;

		run_cpu(r, err, &cpu);
		read_latency(err, &m, &x);
		*worst = x > *worst ? x : *worst;
		*mean += m / 3;
	}
}

/*
 * The live path's two targets; returns 1 when both are met. b: build dir,
 * dir: bench dir.
 */
static int bench_live(const char *b, const char *dir)
{
	char exe[512], gen[512], spec[600], conf[600], file[600], db[600], err[600];
	double worst = 0, mean = 0, cpu, wall;
	int ok = 1;

	snprintf(exe, sizeof(exe), "%s/impactd", b);
	snprintf(gen, sizeof(gen), "%s/tools/genfix", b);
	snprintf(conf, sizeof(conf), "%s/bench_4ch.conf", dir);
	snprintf(db, sizeof(db), "%s/live.db", dir);
	snprintf(err, sizeof(err), "%s/live.err", dir);
	for (int quiet = 0; quiet < 2; quiet++) {
		struct stat sb;
		long rss;

		snprintf(spec, sizeof(spec), "%s/bench_4ch%s.fix", dir, quiet ? "_quiet" : "");
		snprintf(file, sizeof(file), "%s/bench_4ch%s.flac", dir, quiet ? "_quiet" : "");
		make_spec4(spec, conf, strrchr(file, '/') + 1, quiet ? 20 : 60, !quiet);
		if (stat(file, &sb) != 0) {
			char *g[] = { gen, "-o", (char *)dir, spec, NULL };

			run(g, &rss);
		}
	}
	/* latency: three replays of 60 s with 29 hits each, the records kept (the default) */
	snprintf(file, sizeof(file), "%s/bench_4ch.flac", dir);
	replay_latency(exe, file, conf, db, err, &mean, &worst);
	printf("bench: 4 ch 51.2 kHz, record -> verdict + averages: mean %.2f ms, max %.2f ms "
	       "(<= 10)\n", mean, worst);
	if (worst > 10)
		ok = 0;
	{	/* the same hits without the hammer: the double-hit test reads all three responses */
		char conf3[600];
		FILE *c;

		snprintf(conf3, sizeof(conf3), "%s/bench_3acc.conf", dir);
		if ((c = fopen(conf3, "w")) == NULL) {
			perror(conf3);
			exit(1);
		}
		fprintf(c, "[acquisition]\nsample_rate = 51200\nrange_v = 5\n"
			   "[channel radial]\nindex = 1\nsensitivity_mv_g = 10\n"
			   "[channel axial]\nindex = 2\nsensitivity_mv_g = 10\n"
			   "[channel lateral]\nindex = 3\nsensitivity_mv_g = 10\n"
			   "[trigger]\nchannel = radial\nlevel = 20\n[analysis]\nblock = 32768\n");
		fclose(c);
		replay_latency(exe, file, conf3, db, err, &mean, &worst);
		printf("bench: 3 responses, no hammer, 51.2 kHz (the double-hit test on all three): "
		       "mean %.2f ms, max %.2f ms (<= 10)\n", mean, worst);
		if (worst > 10)
			ok = 0;
	}
	/* armed and waiting: 20 s paced in real time, no hit */
	snprintf(file, sizeof(file), "%s/bench_4ch_quiet.flac", dir);
	{
		char *r[] = { exe, "--replay", file, "--config", conf, "--db", db, "--realtime", NULL };

		wall = run_cpu(r, err, &cpu);
	}
	printf("bench: 4 ch 51.2 kHz armed, no hit, real time: %.1f s wall, %.3f s CPU = %.2f %% "
	       "of one core (<= 1)\n", wall, cpu, 100 * cpu / wall);
	if (cpu > 0.01 * wall)
		ok = 0;
	return ok;
}

/*
 * The store over 1000 runs: run 1 of db (a replay of the 1-minute file) is
 * copied 999 times in SQL, as other wheels and dates; then the band query
 * of docs/schema.md, `impactctl runs` and `impactctl spectrum` are timed.
 * Target: the band query under 100 ms.
 */
static int bench_store(const char *b, const char *db)
{
	static const char *const copy =
		"INSERT INTO runs (parent_run_id, wheel, started_at, source, source_sha256, sample_rate,"
		" block, frames, window, exp_decay_per_s, force_window_s, averages_target, accepted,"
		" rejected, config, program_version)"
		" SELECT NULL, printf('W-%d', ?1 % 50), strftime('%Y-%m-%dT%H:%M:%SZ', '2026-01-01', printf('+%d hours', ?1)),"
		" source, source_sha256, sample_rate, block, frames, window, exp_decay_per_s,"
		" force_window_s, averages_target, accepted, rejected, config, program_version"
		" FROM runs WHERE id = 1;"
		"INSERT INTO channels SELECT last_insert_rowid(), position, name, file_index, kind, unit,"
		" sensitivity, sensitivity_unit, noise_floor FROM channels WHERE run_id = 1;";
	static const char *const band =
		"SELECT run_id, max(magnitude) FROM spectrum_lines WHERE channel = 'radial'"
		" AND quantity = 'acceleration_spectrum' AND frequency_hz BETWEEN 1700 AND 1900"
		" GROUP BY run_id";
	sqlite3 *d;
	sqlite3_stmt *q;
	char exe[512], out[600];
	double t, best = 1e30, t_runs = 1e30, t_spec = 1e30;
	long rss, rows = 0, nruns;
	struct stat sb;
	int ok;

	if (sqlite3_open(db, &d) != SQLITE_OK)
		return 0;
	sqlite3_exec(d, "PRAGMA journal_mode = WAL; DELETE FROM runs WHERE id > 1;"
		     "DELETE FROM spectra WHERE run_id > 1; DELETE FROM channels WHERE run_id > 1;"
		     "DELETE FROM peaks WHERE run_id > 1; DELETE FROM hits WHERE run_id > 1", NULL, NULL, NULL);
	printf("bench: building a database of 1000 runs...\n");
	fflush(stdout);
	sqlite3_exec(d, "BEGIN", NULL, NULL, NULL);
	for (int i = 2; i <= 1000; i++) {
		const char *tail = copy;
		int64_t id;

		while (tail && *tail) {
			sqlite3_prepare_v2(d, tail, -1, &q, &tail);
			if (q == NULL)
				break;
			sqlite3_bind_int(q, 1, i);
			sqlite3_step(q);
			sqlite3_finalize(q);
		}
		id = sqlite3_last_insert_rowid(d);
		(void)id;
	}
	/* every run's spectra, bins and peaks: copied from run 1, keyed to each run */
	sqlite3_exec(d,
		"INSERT INTO spectra (run_id, channel, quantity, df_hz, unit)"
		" SELECT r.id, s.channel, s.quantity, s.df_hz, s.unit FROM runs r, spectra s"
		" WHERE r.id > 1 AND s.run_id = 1;"
		"INSERT INTO spectrum_bins SELECT t.id, b.bin, b.frequency_hz,"
		" b.magnitude * (1 + (t.run_id % 7) * 0.01), b.phase_deg, b.coherence"
		" FROM spectra t JOIN spectra s ON s.run_id = 1 AND s.channel = t.channel"
		" AND s.quantity = t.quantity JOIN spectrum_bins b ON b.spectrum_id = s.id WHERE t.run_id > 1;"
		"INSERT INTO peaks SELECT r.id, p.channel, p.kind, p.frequency_hz, p.level_db,"
		" p.damping_ratio, p.coherence, p.prominence_db FROM runs r, peaks p"
		" WHERE r.id > 1 AND p.run_id = 1;"
		"COMMIT; PRAGMA wal_checkpoint(TRUNCATE);", NULL, NULL, NULL);
	sqlite3_prepare_v2(d, "SELECT count(*) FROM runs", -1, &q, NULL);
	sqlite3_step(q);
	nruns = sqlite3_column_int64(q, 0);
	sqlite3_finalize(q);
	for (int rep = 0; rep < 5; rep++) {
		double t0 = now();

		sqlite3_prepare_v2(d, band, -1, &q, NULL);
		rows = 0;
		while (sqlite3_step(q) == SQLITE_ROW)
			rows++;
		sqlite3_finalize(q);
		t = now() - t0;
		if (t < best)
			best = t;
	}
	sqlite3_close(d);
	stat(db, &sb);
	snprintf(exe, sizeof(exe), "%s/impactctl", b);
	snprintf(out, sizeof(out), "%s/bench/out", b);
	for (int rep = 0; rep < 3; rep++) {
		char *r1[] = { exe, "--db", (char *)db, "runs", NULL };
		char *r2[] = { exe, "--db", (char *)db, "spectrum", "500", "--channel", "radial", NULL };

		t = run(r1, &rss);
		if (t < t_runs)
			t_runs = t;
		t = run(r2, &rss);
		if (t < t_spec)
			t_spec = t;
	}
	ok = best < 0.1 && rows == nruns;
	printf("bench: store of %ld runs: %.1f MiB, %.2f MiB per run\n", nruns, sb.st_size / 1048576.0,
	       sb.st_size / 1048576.0 / (double)nruns);
	printf("bench: band query over %ld runs (1.7-1.9 kHz, %ld rows): %.1f ms (< 100)\n", nruns, rows,
	       best * 1e3);
	printf("bench: impactctl runs: %.1f ms; impactctl spectrum (16385 lines): %.1f ms\n",
	       t_runs * 1e3, t_spec * 1e3);
	return ok;
}

/* Start argv with its stdout into a pipe and stderr to err_path; *out: the pipe. */
static pid_t spawn_piped(char *const argv[], const char *err_path, FILE **out)
{
	posix_spawn_file_actions_t fa;
	pid_t pid;
	int fd[2];

	if (pipe(fd) != 0)
		exit(1);
	posix_spawn_file_actions_init(&fa);
	posix_spawn_file_actions_adddup2(&fa, fd[1], 1);
	posix_spawn_file_actions_addclose(&fa, fd[0]);
	posix_spawn_file_actions_addopen(&fa, 2, err_path, O_WRONLY | O_CREAT | O_TRUNC, 0644);
	if (posix_spawn(&pid, argv[0], &fa, NULL, argv, environ) != 0) {
		fprintf(stderr, "bench: cannot run %s\n", argv[0]);
		exit(1);
	}
	posix_spawn_file_actions_destroy(&fa);
	close(fd[1]);
	*out = fdopen(fd[0], "r");
	return pid;
}

/* impactctl --socket sock CMD [ARGS]; its reply line into buf [size: len]. */
static void ctl(const char *b, const char *sock, char *const args[], char *buf, size_t len)
{
	char exe[512];
	char *argv[12] = { exe, "--socket", (char *)sock };
	FILE *f;
	pid_t pid;
	int n = 3;

	for (; args[n - 3] && n < 10; n++)
		argv[n] = args[n - 3];
	argv[n++] = "--json";	/* an option of the command, after it */
	argv[n] = NULL;
	snprintf(exe, sizeof(exe), "%s/impactctl", b);
	pid = spawn_piped(argv, "/dev/null", &f);
	buf[0] = '\0';
	if (fgets(buf, (int)len, f) == NULL)
		buf[0] = '\0';
	fclose(f);
	waitpid(pid, NULL, 0);
}

/* impactd --config conf --socket sock, stderr to err; waits for its socket. Its pid. */
static pid_t start_daemon(const char *exe, const char *conf, const char *sock, const char *err)
{
	char *d[] = { (char *)exe, "--config", (char *)conf, "--socket", (char *)sock, NULL };
	posix_spawn_file_actions_t fa;
	struct stat sb;
	pid_t pid;

	unlink(sock);
	posix_spawn_file_actions_init(&fa);
	posix_spawn_file_actions_addopen(&fa, 2, err, O_WRONLY | O_CREAT | O_TRUNC, 0644);
	if (posix_spawn(&pid, exe, &fa, NULL, d, environ) != 0)
		exit(1);
	posix_spawn_file_actions_destroy(&fa);
	for (int i = 0; i < 200 && stat(sock, &sb) != 0; i++)
		usleep(25000);
	return pid;
}

/*
 * The 10-minute live session, with a page's client connected or not;
 * returns 1 when no sample was lost, the verdicts kept their latency, and
 * the page got every hit.
 */
static int bench_session(const char *b, const char *dir, int page)
{
	char flac[600], counts[600], conf[600], iconf[600], db[600], sock[600], err[600], serr[600];
	char py[600], exe[512], port[32] = "", buf[4096], line[512];
	char *sim_argv[] = { "/usr/bin/python3", py, "--channels", "4", "--data", counts,
			     "--realtime", "--loop", NULL };
	double seconds = getenv("BENCH_LIVE_SECONDS") ? atof(getenv("BENCH_LIVE_SECONDS")) : 600;
	long long frames, gaps, hits, expect;
	int ok = 1, worst_overruns = 0, lost_seen = 0;
	pid_t sim, daemon;
	FILE *f, *in, *out;
	struct rusage ru;
	struct bench_page_counts pc = { 0 };
	double t0, wall, cpu;
	int st;

	snprintf(flac, sizeof(flac), "%s/bench_4ch.flac", dir);
	snprintf(counts, sizeof(counts), "%s/bench_4ch.counts", dir);
	snprintf(conf, sizeof(conf), "%s/bench_4ch.conf", dir);
	snprintf(iconf, sizeof(iconf), "%s/bench_iio.conf", dir);
	snprintf(db, sizeof(db), "%s/session.db", dir);
	snprintf(sock, sizeof(sock), "%s/session.sock", dir);
	snprintf(err, sizeof(err), "%s/session.err", dir);
	snprintf(serr, sizeof(serr), "%s/sim.err", dir);
	snprintf(py, sizeof(py), "tests/fake_iiod.py");
	snprintf(exe, sizeof(exe), "%s/impactd", b);
	remove_db(db);
	{	/* the minute's counts, as the device streams them */
		SF_INFO info = { 0 };
		SNDFILE *sf = sf_open(flac, SFM_READ, &info);
		int32_t v[4 * 1024];
		sf_count_t n;

		out = fopen(counts, "wb");
		if (sf == NULL || out == NULL || info.channels != 4) {
			fprintf(stderr, "bench: cannot convert %s\n", flac);
			exit(1);
		}
		while ((n = sf_readf_int(sf, v, 1024)) > 0) {
			for (sf_count_t k = 0; k < 4 * n; k++)
				v[k] >>= 8;
			fwrite(v, sizeof(int32_t), (size_t)(4 * n), out);
		}
		fclose(out);
		sf_close(sf);
	}
	sim = spawn_piped(sim_argv, serr, &f);
	if (fgets(port, sizeof(port), f) == NULL || atoi(port) <= 0) {
		fprintf(stderr, "bench: the simulator did not start: see %s\n", serr);
		exit(1);
	}
	fclose(f);
	in = fopen(conf, "r");
	out = fopen(iconf, "w");
	while (in && out && fgets(line, sizeof(line), in)) {
		fputs(line, out);
		if (strncmp(line, "[acquisition]", 13) == 0)
			fprintf(out, "driver = iio\nuri = ip:127.0.0.1:%d\ndevice = cf_axi_adc\n", atoi(port));
	}
	if (in == NULL || out == NULL)
		exit(1);
	fprintf(out, "[store]\ndb = %s\n[daemon]\nhttp = 127.0.0.1:0\n", db);	/* any free port */
	fclose(in);
	fclose(out);
	daemon = start_daemon(exe, iconf, sock, err);
	printf("bench: live session over iio, 4 ch 51.2 kHz paced in real time, %.0f s, %s...\n",
	       seconds, page ? "a page connected (events, level, every hit's view)" : "no page");
	fflush(stdout);
	ctl(b, sock, (char *[]){ "start", "--wheel", "BENCH", "--averages", "0", NULL }, buf, sizeof(buf));
	if (strstr(buf, "\"ok\":true") == NULL) {
		fprintf(stderr, "bench: the session did not start: %s (see %s)\n", buf, err);
		exit(1);
	}
	if (page && bench_page_start(sock) < 0) {
		fprintf(stderr, "bench: the page's client cannot connect (see %s)\n", err);
		exit(1);
	}
	t0 = now();
	while (now() - t0 < seconds) {
		const char *p;

		usleep(200000);
		ctl(b, sock, (char *[]){ "status", NULL }, buf, sizeof(buf));
		if ((p = strstr(buf, "\"overruns\":")) && atoi(p + 11) > worst_overruns)
			worst_overruns = atoi(p + 11);
		if (strstr(buf, "\"state\":\"device_lost\""))
			lost_seen = 1;
	}
	wall = now() - t0;	/* the stream's time: stop then stores the run */
	ctl(b, sock, (char *[]){ "stop", NULL }, buf, sizeof(buf));
	if (page)
		bench_page_stop(&pc);
	kill(daemon, SIGTERM);
	while (wait4(daemon, &st, 0, &ru) < 0 && errno == EINTR)
		;
	kill(sim, SIGTERM);
	waitpid(sim, NULL, 0);
	cpu = (double)ru.ru_utime.tv_sec + 1e-6 * (double)ru.ru_utime.tv_usec +
	      (double)ru.ru_stime.tv_sec + 1e-6 * (double)ru.ru_stime.tv_usec;
	frames = sql_int(db, "SELECT frames FROM runs WHERE wheel = 'BENCH'");
	gaps = sql_int(db, "SELECT count(*) FROM gaps");
	hits = sql_int(db, "SELECT count(*) FROM hits WHERE reason IS NOT 'truncated'");
	expect = 29 * (frames / (60 * 51200));	/* 29 hits in each whole minute of the loop */
	printf("bench: live session: %lld frames in %.1f s (%.1f frames/s, 51200 paced), gaps %lld, "
	       "overruns %d, device lost %s, %lld hits (>= %lld), impactd %.2f %% of one core\n",
	       frames, wall, (double)frames / wall, gaps, worst_overruns, lost_seen ? "yes" : "never",
	       hits, expect, 100 * cpu / wall);
	/* kept up with the clock: all but the last half second (the buffers in flight at stop) */
	if (frames < 0 || gaps != 0 || worst_overruns || lost_seen || hits < expect ||
	    (double)frames < 51200.0 * (wall - 0.5))
		ok = 0;
	if (page) {	/* every hit reached it, and its view was read; the level at 10 a second */
		long long all = sql_int(db, "SELECT count(*) FROM hits");

		printf("bench: the page got %ld events, %ld hits of %lld, %ld views (%.1f KiB each), "
		       "%ld level snapshots (%.1f a second)\n", pc.events, pc.hits, all, pc.views,
		       pc.views ? (double)pc.view_bytes / (double)pc.views / 1024 : 0.0, pc.levels,
		       (double)pc.levels / wall);
		if (pc.hits != all || pc.views != pc.hits || (double)pc.levels < 5 * (wall - 1))
			ok = 0;
	}
	printf("bench: no sample lost in the live session%s: %s\n", page ? " with the page" : "",
	       ok ? "yes" : "NO");
	{	/* the session's own latency: with the copies that verdict overrides need */
		double m, x;

		read_latency(err, &m, &x);
		printf("bench: live session, record -> verdict + averages: mean %.2f ms, max %.2f ms "
		       "(<= 10)\n", m, x);
		if (x > 10)
			ok = 0;
	}
	return ok;
}


/* ---- the soak: back-to-back sessions, a watcher and 16 abusive clients ---- */

static long proc_rss_kib(pid_t pid)
{
	char path[64], line[256];
	long kib = -1;
	FILE *f;

	snprintf(path, sizeof(path), "/proc/%d/status", (int)pid);
	if ((f = fopen(path, "r")) == NULL)
		return -1;
	while (fgets(line, sizeof(line), f))
		if (sscanf(line, "VmRSS: %ld kB", &kib) == 1)
			break;
	fclose(f);
	return kib;
}

/* The daemon's open files but its sockets (the clients' come and go with them). */
static int proc_fds(pid_t pid)
{
	char path[64], link[600], target[256];
	struct dirent *e;
	int n = 0;
	DIR *d;

	snprintf(path, sizeof(path), "/proc/%d/fd", (int)pid);
	if ((d = opendir(path)) == NULL)
		return -1;
	while ((e = readdir(d)) != NULL) {
		ssize_t k;

		if (e->d_name[0] == '.')
			continue;
		snprintf(link, sizeof(link), "%s/%s", path, e->d_name);
		k = readlink(link, target, sizeof(target) - 1);
		n += k > 0 && strncmp(target, "socket:", 7) != 0;
	}
	closedir(d);
	return n;
}

static int sock_connect(const char *path)
{
	struct sockaddr_un sa = { .sun_family = AF_UNIX };
	int fd = socket(AF_UNIX, SOCK_STREAM | SOCK_CLOEXEC, 0);

	if (strlen(path) >= sizeof(sa.sun_path)) {
		close(fd);
		return -1;
	}
	memcpy(sa.sun_path, path, strlen(path) + 1);
	if (fd >= 0 && connect(fd, (struct sockaddr *)&sa, sizeof(sa)) != 0) {
		close(fd);
		return -1;
	}
	return fd;
}

/* One byte to each abuser, never a newline; a dropped one connects again. */
static void trickle(const char *sock, int *ab, int n, long *reconnects)
{
	for (int i = 0; i < n; i++) {
		char junk[64];

		if (ab[i] >= 0 && recv(ab[i], junk, sizeof(junk), MSG_DONTWAIT) == 0) {
			close(ab[i]);	/* the daemon dropped it */
			ab[i] = -1;
		}
		if (ab[i] >= 0 && send(ab[i], "{", 1, MSG_NOSIGNAL | MSG_DONTWAIT) != 1) {
			close(ab[i]);
			ab[i] = -1;
		}
		if (ab[i] < 0 && (ab[i] = sock_connect(sock)) >= 0)
			(*reconnects)++;
	}
}

/* Wait up to timeout_s for a watcher line holding needle, trickling meanwhile. 1 if it came. */
static int soak_wait(int wfd, const char *needle, double timeout_s, const char *sock, int *ab,
		     long *reconnects)
{
	static char buf[65536];
	static size_t have;
	double t0 = now(), last = 0;

	while (now() - t0 < timeout_s) {
		struct pollfd p = { .fd = wfd, .events = POLLIN };
		char *nl;

		if (now() - last >= 1.0) {
			trickle(sock, ab, 16, reconnects);
			last = now();
		}
		if (poll(&p, 1, 100) > 0) {
			ssize_t r = recv(wfd, buf + have, sizeof(buf) - 1 - have, 0);

			if (r <= 0)
				return 0;
			have += (size_t)r;
		}
		buf[have] = '\0';
		while ((nl = strchr(buf, '\n')) != NULL) {
			int hit;

			*nl = '\0';
			hit = strstr(buf, needle) != NULL;
			memmove(buf, nl + 1, have - (size_t)(nl + 1 - buf) + 1);
			have -= (size_t)(nl + 1 - buf);
			if (hit)
				return 1;
		}
	}
	return 0;
}

/*
 * BENCH_SOAK_SECONDS (600) of sessions back to back, each stopping itself
 * at 3 accepted hits of the replay fixture paced in real time, with a
 * watcher and 16 clients that trickle a byte a second and never end a
 * line. Met when every session started is stored, and the daemon's RSS and
 * open files stay flat (after the first 3 sessions, which warm its caches).
 */
static int bench_soak(const char *b, const char *dir)
{
	double seconds = getenv("BENCH_SOAK_SECONDS") ? atof(getenv("BENCH_SOAK_SECONDS")) : 600;
	char conf[600], db[600], sock[600], err[600], exe[512], line[512], buf[4096];
	int ab[16], wfd, ok = 1, started = 0, stored = 0, refused = 0, fds0 = -1, fds1 = -1;
	long rss0 = -1, rss1 = -1, reconnects = 0;
	pid_t daemon;
	FILE *in, *out;
	double t0;

	snprintf(conf, sizeof(conf), "%s/soak.conf", dir);
	snprintf(db, sizeof(db), "%s/soak.db", dir);
	snprintf(sock, sizeof(sock), "%s/soak.sock", dir);
	snprintf(err, sizeof(err), "%s/soak.err", dir);
	snprintf(exe, sizeof(exe), "%s/impactd", b);
	remove_db(db);
	in = fopen("fixtures/wheel_2acc_51k2.conf", "r");
	out = fopen(conf, "w");
	while (in && out && fgets(line, sizeof(line), in)) {
		fputs(line, out);
		if (strncmp(line, "[acquisition]", 13) == 0)
			fprintf(out, "file = %s/fixtures/wheel_2acc_51k2.flac\n", b);
	}
	if (in == NULL || out == NULL)
		exit(1);
	fprintf(out, "\n[store]\ndb = %s\n\n[daemon]\nrecord_dir = %s/soak-rec\n", db, dir);
	fclose(in);
	fclose(out);
	daemon = start_daemon(exe, conf, sock, err);
	if ((wfd = sock_connect(sock)) < 0 || send(wfd, "{\"v\":1,\"cmd\":\"watch\"}\n", 24, 0) != 24) {
		fprintf(stderr, "bench: the soak's watcher cannot connect (see %s)\n", err);
		exit(1);
	}
	for (int i = 0; i < 16; i++)
		ab[i] = -1;
	printf("bench: soak, %.0f s of back-to-back sessions, a watcher and 16 abusive clients...\n",
	       seconds);
	fflush(stdout);
	t0 = now();
	while (now() - t0 < seconds) {
		char wheel[32];

		snprintf(wheel, sizeof(wheel), "SOAK-%d", started + 1);
		trickle(sock, ab, 16, &reconnects);
		ctl(b, sock, (char *[]){ "start", "--wheel", wheel, "--averages", "3", NULL }, buf,
		    sizeof(buf));
		if (strstr(buf, "\"ok\":true") == NULL) {
			refused++;	/* a slot was not to be had this time: the next try */
			if (refused > 1000) {
				ok = 0;
				break;
			}
			usleep(200000);
			continue;
		}
		started++;
		if (!soak_wait(wfd, "\"event\":\"stored\"", 60, sock, ab, &reconnects)) {
			fprintf(stderr, "bench: soak session %d was not stored (see %s)\n", started, err);
			ok = 0;
			break;
		}
		stored++;
		if (stored == 3) {
			rss0 = proc_rss_kib(daemon);
			fds0 = proc_fds(daemon);
		}
		rss1 = proc_rss_kib(daemon);
		fds1 = proc_fds(daemon);
	}
	for (int i = 0; i < 16; i++)
		if (ab[i] >= 0)
			close(ab[i]);
	close(wfd);
	kill(daemon, SIGTERM);
	waitpid(daemon, NULL, 0);
	{
		long long in_db = sql_int(db, "SELECT count(*) FROM runs WHERE wheel LIKE 'SOAK-%'");

		printf("bench: soak: %d sessions started, %d stored (%lld in the store), %d starts that "
		       "found no slot at once, %ld abusive reconnections; daemon RSS %.1f -> %.1f MiB, "
		       "open files (not sockets) %d -> %d\n", started, stored, in_db, refused, reconnects,
		       rss0 / 1024.0, rss1 / 1024.0, fds0, fds1);
		if (started < 10 || stored != started || in_db != started || rss0 < 0 ||
		    rss1 - rss0 > 2 * 1024 || fds1 != fds0)
			ok = 0;
	}
	printf("bench: soak: every session stored, memory and files flat: %s\n", ok ? "yes" : "NO");
	return ok;
}

/* BENCH_ONLY names this part. */
static int only(const char *part)
{
	const char *v = getenv("BENCH_ONLY");

	return v && strcmp(v, part) == 0;
}

int main(int argc, char **argv)
{
	const char *b = argc > 1 ? argv[1] : "build";
	char dir[512], exe[512], conf[512];
	long rss;
	int ok = 1;

	snprintf(dir, sizeof(dir), "%s/bench", b);
	mkdir(dir, 0755);
	snprintf(exe, sizeof(exe), "%s/impactd", b);
	snprintf(conf, sizeof(conf), "fixtures/wheel_2acc_51k2.conf");

	if (only("soak"))
		return bench_soak(b, dir) ? 0 : 1;	/* the soak alone, for a check */
	if (only("fit"))
		return bench_fit() ? 0 : 1;		/* the modal fit alone */
	if (only("central"))
		return bench_central(b, dir) ? 0 : 1;	/* the workshop's central store alone */
	if (only("files"))	/* the replays' ratios */
		return bench_replay(b, dir) ? 0 : 1;
	if (only("latency"))	/* and armed */
		return bench_live(b, dir) ? 0 : 1;
	if (only("session"))	/* the live path */
		return bench_live(b, dir) && bench_session(b, dir, 0) && bench_session(b, dir, 1) ? 0 : 1;
	if (!bench_replay(b, dir))
		ok = 0;
	/* the store: a fresh database holding one run of the 1-minute file, grown to 1000 */
	{
		char sdb[600], file[600];
		char *r[] = { exe, "--replay", file, "--config", conf, "--db", sdb, NULL };

		snprintf(sdb, sizeof(sdb), "%s/store.db", dir);
		snprintf(file, sizeof(file), "%s/bench_1min.flac", dir);
		remove_db(sdb);
		run(r, &rss);
		if (!bench_store(b, sdb))
			ok = 0;
	}
	if (!bench_fit())
		ok = 0;
	if (!bench_central(b, dir))
		ok = 0;
	if (!bench_live(b, dir))
		ok = 0;
	if (only("replay")) {
		printf("bench: BENCH_ONLY=replay: the live session and the soak not run\n");
		printf("bench: %s\n", ok ? "these targets met" : "TARGET MISSED");
		return ok ? 0 : 1;
	}
	if (!bench_session(b, dir, 0) || !bench_session(b, dir, 1))
		ok = 0;
	if (!bench_soak(b, dir))
		ok = 0;
	printf("bench: %s\n", ok ? "all targets met" : "TARGET MISSED");
	return ok ? 0 : 1;
}
