/*
 * bench_replay.c - make bench's replay figures, as users run it: the
 * default configuration (every hit's record kept), into a new database
 * and into one that already holds runs.
 *
 * Files (generated once by genfix, kept in BUILD/bench): 1, 10 and 60
 * minutes of 2 channels at 51.2 kHz, 24-bit FLAC, a hit every 2 s; and 1
 * minute of 16 channels, 24-bit WAV (a configuration of 16 channels, the
 * rest default). Each round times, one after the other, the bare
 * single-thread libsndfile decode (bench_decode), a replay into a new
 * database and a replay into the growing one; a ratio is that round's
 * replay over that round's decode, and the median of the rounds is held to
 * the target, the range printed. Peak RSS is every child's, from wait4.
 *
 * Targets (issue 13): 10 and 60 minutes into a new database <= 1.0 x the
 * decode; 16 channels <= 1.5 x; peak RSS <= 32 MiB for every file, new
 * and existing database; 16 one-minute files with --jobs 2 in <= 0.6 x
 * the time of one after another. Reported: the database's bytes per hit
 * against the record's share of the source FLAC.
 */
#include "bench_replay.h"
#include "bench_util.h"

#include <stdio.h>
#include <stdlib.h>
#include <string.h>
#include <sys/stat.h>
#include <unistd.h>

#define MAX_ROUNDS 9

struct file {
	const char *name;
	double seconds;
	int nch, rounds;
	const char *format;
	double target;			/* ratio into a new database; 0: none */
};

static const struct file files[] = {
	{ "bench_1min.flac", 60, 2, 7, "flac24", 0 },
	{ "bench_10min.flac", 600, 2, 5, "flac24", 1.0 },
	{ "bench_60min.flac", 3600, 2, 3, "flac24", 1.0 },
	{ "bench_16ch.wav", 60, 16, 5, "wav24", 1.5 },
};

static int cmp_double(const void *a, const void *b)
{
	double x = *(const double *)a, y = *(const double *)b;

	return (x > y) - (x < y);
}

static double median(double *v, int n)
{
	qsort(v, (size_t)n, sizeof(*v), cmp_double);
	return n % 2 ? v[n / 2] : 0.5 * (v[n / 2 - 1] + v[n / 2]);
}

static long long file_bytes(const char *path)
{
	struct stat sb;

	return stat(path, &sb) == 0 ? (long long)sb.st_size : 0;
}

/* The 16-channel configuration: the defaults with 16 accelerometers. */
static void write_conf16(const char *path)
{
	FILE *f = fopen(path, "w");

	if (f == NULL) {
		perror(path);
		exit(1);
	}
	for (int c = 0; c < 16; c++)
		fprintf(f, "[channel %s%.0d]\nindex = %d\nsensitivity_mv_g = 10\n",
			c % 2 ? "axial" : "radial", c / 2, c);
	fclose(f);
}

/* The file, generated when it is not there yet. */
static void ensure(const char *b, const char *dir, const struct file *f, char *path, size_t len)
{
	char spec[600], gen[512];
	char *g[] = { gen, "-o", (char *)dir, spec, NULL };
	long rss;

	snprintf(path, len, "%s/%s", dir, f->name);
	if (file_bytes(path) > 0)
		return;
	snprintf(spec, sizeof(spec), "%s/%s.fix", dir, f->name);
	snprintf(gen, sizeof(gen), "%s/tools/genfix", b);
	printf("bench: generating %s (%g s, %d channels)...\n", path, f->seconds, f->nch);
	fflush(stdout);
	make_spec(spec, f->name, f->seconds, f->nch, f->format);
	run(g, &rss);
}

/* One file's rounds; 1 when its targets are met. */
static int bench_file(const char *b, const char *dir, const struct file *f)
{
	char exe[512], dec[512], file[600], conf[600], fresh[600], grown[600];
	char *d[] = { dec, file, NULL };
	char *r_new[] = { exe, "--replay", file, "--db", fresh, "--config", conf, NULL };
	char *r_old[] = { exe, "--replay", file, "--db", grown, "--config", conf, NULL };
	double t_dec[MAX_ROUNDS], q_new[MAX_ROUNDS], q_old[MAX_ROUNDS], best_dec = 1e30,
	       lo_new = 1e30, hi_new = 0, m_new, m_old;
	long rss, rss_new = 0, rss_old = 0, rss_dec = 0;
	long long hits, db_bytes, blob, frames;
	int ok = 1;

	snprintf(exe, sizeof(exe), "%s/impactd", b);
	snprintf(dec, sizeof(dec), "%s/tools/bench_decode", b);
	snprintf(fresh, sizeof(fresh), "%s/new.db", dir);
	snprintf(grown, sizeof(grown), "%s/grown-%d.db", dir, f->nch);
	ensure(b, dir, f, file, sizeof(file));
	if (f->nch == 2) {	/* the default configuration, as it is */
		r_new[5] = r_old[5] = NULL;
	} else {
		snprintf(conf, sizeof(conf), "%s/16ch.conf", dir);
		write_conf16(conf);
	}
	for (int i = 0; i < f->rounds; i++) {
		double t;

		t_dec[i] = run(d, &rss);
		if (t_dec[i] < best_dec)
			best_dec = t_dec[i];
		if (rss > rss_dec)
			rss_dec = rss;
		remove_db(fresh);
		t = run(r_new, &rss);
		q_new[i] = t / t_dec[i];
		if (q_new[i] < lo_new)
			lo_new = q_new[i];
		if (q_new[i] > hi_new)
			hi_new = q_new[i];
		if (rss > rss_new)
			rss_new = rss;
		q_old[i] = run(r_old, &rss) / t_dec[i];
		if (rss > rss_old)
			rss_old = rss;
	}
	m_new = median(q_new, f->rounds);
	m_old = median(q_old, f->rounds);
	hits = sql_int(fresh, "SELECT count(*) FROM hit_records");
	blob = sql_int(fresh, "SELECT sum(length(data)) FROM hit_records");
	frames = sql_int(fresh, "SELECT frames FROM runs");
	db_bytes = file_bytes(fresh);
	printf("bench: %-17s decode %6.3f s | new db: ratio %.3f [%.3f-%.3f]%s | existing db: "
	       "ratio %.3f | peak RSS decode %.1f, new %.1f, existing %.1f MiB (<= 32)\n",
	       f->name, best_dec, m_new, lo_new, hi_new, f->target > 0 ? (m_new <= f->target ? " (met)"
	       : " (MISSED)") : "", m_old, rss_dec / 1024.0, rss_new / 1024.0, rss_old / 1024.0);
	if (f->target > 0)
		printf("bench: %-17s target <= %.1f x the bare decode\n", "", f->target);
	if (hits > 0 && frames > 0)
		printf("bench: %-17s %lld hits: database %.1f KiB per hit, record blob %.1f KiB, the "
		       "source FLAC's %.1f KiB for a record's frames\n", "", hits,
		       db_bytes / 1024.0 / (double)hits, blob / 1024.0 / (double)hits,
		       file_bytes(file) / (double)frames * (double)sql_int(fresh, "SELECT block FROM runs") / 1024.0);
	if ((f->target > 0 && m_new > f->target) || rss_new > 32 * 1024 || rss_old > 32 * 1024)
		ok = 0;
	remove_db(fresh);
	return ok;
}

/*
 * An archive: 16 one-minute files one after another (--jobs 1) and two at
 * a time (--jobs 2), alternately, three rounds. Target: <= 0.6 x.
 */
static int bench_jobs(const char *b, const char *dir)
{
	char exe[512], file[600], db[600], *argv[40];
	double t1 = 1e30, t2 = 1e30;
	long rss;
	int n = 0;

	snprintf(exe, sizeof(exe), "%s/impactd", b);
	snprintf(file, sizeof(file), "%s/%s", dir, files[0].name);
	snprintf(db, sizeof(db), "%s/jobs.db", dir);
	argv[n++] = exe;
	argv[n++] = "--replay";
	for (int i = 0; i < 16; i++)
		argv[n++] = file;
	argv[n++] = "--db";
	argv[n++] = db;
	argv[n++] = "--quiet";
	argv[n++] = "--jobs";
	argv[n++] = "1";
	argv[n] = NULL;
	for (int round = 0; round < 3; round++) {
		double t;

		argv[n - 1] = "1";
		remove_db(db);
		if ((t = run(argv, &rss)) < t1)
			t1 = t;
		argv[n - 1] = "2";
		remove_db(db);
		if ((t = run(argv, &rss)) < t2)
			t2 = t;
	}
	remove_db(db);
	printf("bench: 16 files of 1 min: one at a time %.2f s, --jobs 2 %.2f s: %.2f x (<= 0.6)%s\n",
	       t1, t2, t2 / t1, t2 <= 0.6 * t1 ? "" : " MISSED");
	return t2 <= 0.6 * t1;
}

int bench_replay(const char *b, const char *dir)
{
	char grown[600];
	int ok = 1;

	for (size_t i = 0; i < sizeof(files) / sizeof(files[0]); i++) {
		snprintf(grown, sizeof(grown), "%s/grown-%d.db", dir, files[i].nch);
		if (i == 0 || files[i].nch != files[i - 1].nch)
			remove_db(grown);
		if (!bench_file(b, dir, &files[i]))
			ok = 0;
		fflush(stdout);
	}
	if (!bench_jobs(b, dir))
		ok = 0;
	return ok;
}
