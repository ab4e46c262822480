/*
 * bench_central.c - the central store's figures (see bench_central.h).
 *
 * A stand's store of 1000 runs: the fixture wheel_2acc_51k2 replayed once
 * (9 hits, every record kept, its spectra, peaks and fitted modes), then
 * copied in SQL 999 times, every row of every table of the run, each copy
 * with its own UUID, all of wheel W-17. impactctl sync pushes them into a
 * PostgreSQL 15 server of the bench's own (tools/pgserver.h), from empty,
 * once; then, the server settled (a checkpoint), impactctl --db
 * postgresql://... trend --wheel W-17 is timed nine times over the 1000
 * runs: the target is on the median.
 */
#include "bench_central.h"
#include "bench_util.h"
#include "pgserver.h"

#include <sqlite3.h>
#include <stdio.h>
#include <stdlib.h>
#include <string.h>
#include <sys/stat.h>
#include <unistd.h>

#define CENTRAL_RUNS 1000
#define TREND_REPS 9

static int cmp_double(const void *a, const void *b)
{
	double x = *(const double *)a, y = *(const double *)b;

	return (x > y) - (x < y);
}

/* Copy run 1 of d as runs 2..n: every table keyed on run_id, the spectra with their bins. */
static int grow(sqlite3 *d, int n)
{
	static const char *const tables[] = { "channels", "hits", "hit_channels", "peaks", "predictions",
					      "hit_records", "gaps", "modes", "mode_shapes", "mode_fits",
					      "stability", "run_edits" };
	char sql[2048];
	int rc = sqlite3_exec(d, "BEGIN", NULL, NULL, NULL);

	/* the runs rows: their own UUIDs (version 4 form), W-17 */
	snprintf(sql, sizeof(sql),
		 "WITH RECURSIVE k(i) AS (SELECT 2 UNION ALL SELECT i + 1 FROM k WHERE i < %d)"
		 " INSERT INTO runs (id, parent_run_id, wheel, started_at, source, source_sha256, sample_rate,"
		 " block, frames, window, exp_decay_per_s, force_window_s, averages_target, accepted, rejected,"
		 " config, program_version, operator, notes, recording, stored_at, uuid, stand)"
		 " SELECT i, NULL, 'W-17', strftime('%%Y-%%m-%%dT%%H:%%M:%%SZ', '2026-01-01', printf('+%%d hours', i)),"
		 " source, source_sha256, sample_rate, block, frames, window, exp_decay_per_s, force_window_s,"
		 " averages_target, accepted, rejected, config, program_version, operator, notes, recording,"
		 " strftime('%%Y-%%m-%%dT%%H:%%M:%%SZ', '2026-01-01', printf('+%%d hours', i)),"
		 " lower(hex(randomblob(4))) || '-' || lower(hex(randomblob(2))) || '-4' ||"
		 " substr(lower(hex(randomblob(2))), 2) || '-a' || substr(lower(hex(randomblob(2))), 2) || '-' ||"
		 " lower(hex(randomblob(6))), printf('stand-%%d', i %% 3) FROM k, runs WHERE runs.id = 1", n);
	rc = rc || sqlite3_exec(d, sql, NULL, NULL, NULL);
	rc = rc || sqlite3_exec(d, "UPDATE runs SET wheel = 'W-17', stand = 'stand-0' WHERE id = 1", NULL, NULL, NULL);
	for (size_t t = 0; rc == 0 && t < sizeof(tables) / sizeof(tables[0]); t++) {
		char cols[1024] = "";
		sqlite3_stmt *q;

		snprintf(sql, sizeof(sql), "SELECT group_concat(CASE name WHEN 'run_id' THEN 'r.id' ELSE"
			 " 'x.\"' || name || '\"' END, ', ') FROM pragma_table_info('%s')", tables[t]);
		if (sqlite3_prepare_v2(d, sql, -1, &q, NULL) != SQLITE_OK)
			return -1;
		if (sqlite3_step(q) == SQLITE_ROW)
			snprintf(cols, sizeof(cols), "%s", (const char *)sqlite3_column_text(q, 0));
		sqlite3_finalize(q);
		snprintf(sql, sizeof(sql), "INSERT INTO \"%s\" SELECT %s FROM runs r, \"%s\" x WHERE r.id > 1"
			 " AND x.run_id = 1", tables[t], cols, tables[t]);
		rc = sqlite3_exec(d, sql, NULL, NULL, NULL);
	}
	rc = rc || sqlite3_exec(d,
		"INSERT INTO spectra (run_id, channel, quantity, df_hz, unit)"
		" SELECT r.id, s.channel, s.quantity, s.df_hz, s.unit FROM runs r, spectra s"
		" WHERE r.id > 1 AND s.run_id = 1 ORDER BY r.id, s.id;"
		"INSERT INTO spectrum_bins SELECT t.id, b.bin, b.frequency_hz, b.magnitude, b.phase_deg,"
		" b.coherence FROM spectra t JOIN spectra s ON s.run_id = 1 AND s.channel = t.channel"
		" AND s.quantity = t.quantity JOIN spectrum_bins b ON b.spectrum_id = s.id WHERE t.run_id > 1;"
		"COMMIT; PRAGMA wal_checkpoint(TRUNCATE);", NULL, NULL, NULL);
	if (rc)
		fprintf(stderr, "bench: central: cannot grow the store: %s\n", sqlite3_errmsg(d));
	return rc ? -1 : 0;
}

int bench_central(const char *b, const char *dir)
{
	char pg[600], url[800], db[700], exe[600], ctl[600], file[600], err[700], cmd[700];
	char *replay[] = { exe, "--replay", file, "--config", "fixtures/wheel_2acc_51k2.conf", "--db", db,
			   "--wheel", "W-17", "--quiet", NULL };
	char *sync[] = { ctl, "--db", db, "sync", "--to", url, NULL };
	char *trend[] = { ctl, "--db", url, "trend", "--wheel", "W-17", "--csv", NULL };
	double t_sync, t, best = 1e30, worst = 0, cpu, ts[TREND_REPS];
	long long runs;
	long rss;
	sqlite3 *d;
	int ok, rc;

	snprintf(pg, sizeof(pg), "%s/central", dir);
	snprintf(cmd, sizeof(cmd), "rm -rf '%s'", pg);	/* a server and a store of an earlier bench */
	if (system(cmd) != 0 || mkdir(pg, 0755) != 0) {
		printf("bench: central store: cannot make %s\n", pg);
		return 0;
	}
	if ((rc = pgserver_start(pg, url, sizeof(url))) < 0) {
		printf("bench: central store: %s\n", rc == -1 ? "no PostgreSQL 15 server programs: not measured"
				: "the PostgreSQL server did not start (see its pg.log)");
		return 0;
	}
	snprintf(exe, sizeof(exe), "%s/impactd", b);
	snprintf(ctl, sizeof(ctl), "%s/impactctl", b);
	snprintf(file, sizeof(file), "%s/fixtures/wheel_2acc_51k2.flac", b);
	snprintf(db, sizeof(db), "%s/stand.db", pg);
	snprintf(err, sizeof(err), "%s/sync.err", pg);
	run(replay, &rss);
	if (sqlite3_open(db, &d) != SQLITE_OK || grow(d, CENTRAL_RUNS) < 0) {
		sqlite3_close(d);
		pgserver_stop(pg);
		return 0;
	}
	sqlite3_close(d);
	runs = sql_int(db, "SELECT count(*) FROM runs");
	printf("bench: central store: a stand's store of %lld runs (%lld spectrum lines, %lld records)\n", runs,
	       sql_int(db, "SELECT count(*) FROM spectrum_bins"), sql_int(db, "SELECT count(*) FROM hit_records"));
	fflush(stdout);
	t_sync = run_cpu(sync, err, &cpu);
	printf("bench: impactctl sync of %lld runs into an empty central store: %.1f s (%.1f ms a run; "
	       "impactctl's CPU %.1f s)\n", runs, t_sync, 1e3 * t_sync / (double)runs, cpu);
	/* the server settled after taking the 1000 runs, as an analyst finds it (a checkpoint) */
	{
		char *settle[] = { "/usr/bin/psql", "-XAtq", "-d", url, "-c", "CHECKPOINT", NULL };

		run(settle, &rss);
	}
	for (int rep = 0; rep < TREND_REPS; rep++) {
		ts[rep] = run_cpu(trend, err, &cpu);
		best = ts[rep] < best ? ts[rep] : best;
		worst = ts[rep] > worst ? ts[rep] : worst;
	}
	qsort(ts, TREND_REPS, sizeof(ts[0]), cmp_double);
	t = ts[TREND_REPS / 2];
	ok = t < 0.2;
	printf("bench: impactctl trend --wheel W-17 over %lld runs in PostgreSQL: median %.0f ms of %d "
	       "(best %.0f, worst %.0f; target 200 ms): %s\n", runs, 1e3 * t, TREND_REPS, 1e3 * best, 1e3 * worst,
	       ok ? "met" : "MISSED");
	if (getenv("BENCH_CENTRAL_KEEP"))	/* to look into it: the server stays up */
		printf("bench: the central store stays up: %s\n", url);
	else
		pgserver_stop(pg);
	return ok;
}
