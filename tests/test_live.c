/*
 * test_live.c - live sessions end to end over the libiio driver: impactd
 * in daemon mode reads tests/fake_iiod.py, which streams a generated
 * fixture's counts as a 24-bit device paced in real time, through the real
 * libiio client.
 *
 * 1. A clean session (impactctl start): hits arrive, impactctl status shows
 *    the progress, the session
 *    completes at its target, and the stored run equals `impactd --replay`
 *    of the same fixture, verdicts, records and spectra bit for bit. The
 *    session's recording (record = on) replayed stores the same run again.
 * 2. Faults: the device drops the connection inside the second hit's
 *    record and is down for a second (a restart), then stalls inside the
 *    seventh hit's record past the timeout. The daemon says device_lost,
 *    reconnects, completes the session; the two hits across the gaps are
 *    rejected as data_gap, the gaps are stored, and every accepted record is
 *    one of the replay's records, bit for bit: nothing spliced was averaged.
 * 3. SIGTERM while the device is lost: a prompt, clean stop, the session
 *    stored with its gap.
 * 4. Reconnection checks: a device back with another scale (the hits after
 *    it rejected, the recording ended there), one back without a channel
 *    (device_incompatible, said once), and SIGTERM while a reconnection
 *    hangs inside libiio.
 */
#include "harness.h"

#include <errno.h>
#include <signal.h>
#include <sndfile.h>
#include <sqlite3.h>
#include <stdbool.h>
#include <stdio.h>
#include <stdlib.h>
#include <string.h>
#include <sys/wait.h>
#include <time.h>
#include <unistd.h>

#define FIX "wheel_2acc_51k2"

static const char *dir;
static char sock[256], db[256], counts[256], recdir[256];
static int daemon_pid, sim_pid;

/* The fixture's counts, as the device streams them: interleaved int32, 24-bit values. */
static void write_counts(void)
{
	h_fixture_counts(FIX ".flac", 2, counts);
}

/* The fixture's configuration on the iio driver at port, into path. */
static void write_conf(const char *path, int port, bool record)
{
	char src[600], line[512];
	FILE *in, *out;

	snprintf(src, sizeof(src), "%s/%s.conf", FIXTURE_DIR, FIX);
	in = fopen(src, "r");
	out = fopen(path, "w");
	assert_non_null(in);
	assert_non_null(out);
	while (fgets(line, sizeof(line), in)) {
		fputs(line, out);
		if (strncmp(line, "[acquisition]", 13) == 0)
			fprintf(out, "driver = iio\nuri = ip:127.0.0.1:%d\ndevice = cf_axi_adc\n", port);
	}
	fprintf(out, "\n[store]\ndb = %s\n\n[daemon]\nrecord = %s\nrecord_dir = %s\n", db,
		record ? "on" : "off", recdir);
	fclose(in);
	fclose(out);
}

static void start_daemon(const char *conf, const char *errlog)
{
	char exe[512];
	char *argv[] = { exe, "--config", (char *)conf, "--socket", sock, NULL };

	snprintf(exe, sizeof(exe), "%s/impactd", BUILD_DIR);
	unlink(sock);
	daemon_pid = h_spawn(argv, NULL, errlog, NULL);
	for (int i = 0; i < 200 && !h_exists(sock); i++)
		usleep(25000);
	assert_true(h_exists(sock));
}

static void stop_daemon(void)
{
	int status;

	assert_int_equal(kill(daemon_pid, SIGTERM), 0);
	assert_int_equal(waitpid(daemon_pid, &status, 0), daemon_pid);
	daemon_pid = 0;
	assert_true(WIFEXITED(status) && WEXITSTATUS(status) == 0);
}

/* impactctl --socket sock ARGS...; its stdout (malloc'ed) and exit status. */
static int impactctl(char **out, char *const args[])
{
	return h_impactctl(sock, dir, out, NULL, args);
}

/* One request, one reply line into buf. */
static const char *request(const char *req, char *buf, size_t len)
{
	int fd = h_ctl_connect(sock, req);

	h_next_line(fd, buf, len, 5000);
	close(fd);
	return buf;
}

/* impactd --replay of the fixture with conf into db (the next run id). */
static void replay(const char *file, const char *conf, const char *averages)
{
	char exe[512], set[64];
	char *argv[] = { exe, "--replay", (char *)file, "--config", (char *)conf, "--db", db,
			 "--wheel", "W-L", "--set", set, NULL };

	snprintf(exe, sizeof(exe), "%s/impactd", BUILD_DIR);
	snprintf(set, sizeof(set), "analysis.averages=%s", averages);
	assert_int_equal(h_run(argv, NULL, NULL), 0);
}

/*
 * Run a and run b hold the same first 4 hits and records, and the same
 * spectra and peaks, bit for bit (a replay of the whole file goes on after
 * the target: its later hits are not_used).
 */
static void same_run(long long a, long long b)
{
	assert_int_equal(h_same_rows(db, "SELECT idx, sample_index, time_s, status, reason,"
				     " double_hit_ratio FROM hits WHERE run_id = ? AND idx <= 4 ORDER BY idx",
				     a, b), 4);
	assert_int_equal(h_same_rows(db, "SELECT hit_idx, start_frame, record_floats(data) FROM hit_records"
				     " WHERE run_id = ? AND hit_idx <= 4 ORDER BY hit_idx", a, b), 4);
	assert_true(h_same_rows(db, "SELECT channel, quantity, frequency_hz, magnitude, phase_deg,"
				" coherence FROM spectrum_lines WHERE run_id = ?"
				" ORDER BY channel, quantity, frequency_hz", a, b) > 30000);
	assert_true(h_same_rows(db, "SELECT channel, kind, frequency_hz, level_db, damping_ratio"
				" FROM peaks WHERE run_id = ? ORDER BY channel, frequency_hz", a, b) > 10);
	assert_int_equal(h_same_rows(db, "SELECT accepted, averages_target FROM runs WHERE id = ?",
				     a, b), 1);
}

/*
 * Start the simulator with sim_args, the daemon on it (configuration and
 * log dir/NAME.conf, dir/NAME.err), a watcher, and a session with
 * `impactctl start` and the arguments start. Returns the watcher's fd; conf and errlog [600] are filled.
 */
static int begin_session(char *const *sim_args, const char *name, bool record, char *const *start,
			 char *conf, char *errlog)
{
	char *out;
	int w, port;

	sim_pid = h_sim_start(counts, 2, sim_args, &port);
	snprintf(conf, 600, "%s/%s.conf", dir, name);
	snprintf(errlog, 600, "%s/%s.err", dir, name);
	write_conf(conf, port, record);
	start_daemon(conf, errlog);
	w = h_ctl_connect(sock, "{\"v\":1,\"cmd\":\"watch\"}\n");
	h_wait_line(w, "\"watching\":true", 5000);
	if (impactctl(&out, start) != 0 || strstr(out, "\"ok\":true,\"state\":\"armed\"") == NULL)
		fail_msg("impactctl start: %s", out);
	free(out);
	return w;
}

static int setup(void **state)
{
	(void)state;
	signal(SIGPIPE, SIG_IGN);
	dir = h_tmpdir();
	snprintf(sock, sizeof(sock), "%s/ctl.sock", dir);
	snprintf(db, sizeof(db), "%s/live.db", dir);
	snprintf(counts, sizeof(counts), "%s/counts.bin", dir);
	snprintf(recdir, sizeof(recdir), "%s/rec", dir);
	return 0;
}

static int teardown(void **state)
{
	(void)state;
	h_kill(daemon_pid);
	h_sim_stop(sim_pid);
	h_rmdir(dir);
	return 0;
}

static void test_session_equals_replay_and_recording(void **state)
{
	char conf[600], errlog[600], buf[4096], fixture[600], rec[1200] = "", *log;
	int w, hits = 0;
	char *rt[] = { "--realtime", NULL };

	(void)state;
	write_counts();		/* record_dir does not exist yet: the daemon makes it */
	w = begin_session(rt, "live", true, (char *[]){ "start", "--wheel", "W-L", "--averages", "3", NULL },
			  conf, errlog);
	for (;;) {
		const char *l = h_next_line(w, buf, sizeof(buf), 20000);

		assert_true(l[0] != '\0');
		if (strstr(l, "\"event\":\"stored\"")) {	/* with the recording's path */
			static const char head[] = "{\"v\":1,\"event\":\"stored\",\"run_id\":1,\"recording\":\"";

			if (strncmp(l, head, sizeof(head) - 1) != 0 || strlen(l) < sizeof(head) + 2)
				fail_msg("stored: %s", l);
			snprintf(rec, sizeof(rec), "%s", l + sizeof(head) - 1);
			rec[strlen(rec) - 2] = '\0';	/* the closing quote and brace */
			break;
		}
		if (strstr(l, "\"event\":\"hit\"") && ++hits == 2) {	/* progress, mid-session */
			char st[4096], *out;

			assert_int_equal(impactctl(&out, (char *[]){ "status", NULL }), 0);
			if (strncmp(out, "armed: wheel W-L, 2/3 accepted, 0 rejected\nlast hit at 2.00", 58) != 0)
				fail_msg("impactctl status: %s", out);
			free(out);
			request("{\"v\":1,\"cmd\":\"status\"}\n", st, sizeof(st));
			if (!strstr(st, "\"state\":\"armed\",\"session\":{\"wheel\":\"W-L\",\"accepted\":2,"
				    "\"rejected\":0,\"target\":3}") ||
			    !strstr(st, "\"device\":{\"driver\":\"iio\",\"sample_rate\":51200,") ||
			    !strstr(st, "\"overruns\":0,\"overrun_frames\":0,\"gaps\":0}"))
				fail_msg("status mid-session: %s", st);
		}
	}
	close(w);
	assert_int_equal(hits, 4);	/* accepted, accepted, double hit, accepted */
	stop_daemon();
	h_sim_stop(sim_pid);
	sim_pid = 0;

	/* the live run equals the replay of the fixture's file (run 2) */
	snprintf(fixture, sizeof(fixture), "%s/%s.flac", GEN_DIR, FIX);
	replay(fixture, conf, "3");
	same_run(1, 2);
	assert_int_equal(h_sql_int(db, "SELECT count(*) FROM runs WHERE id = 1 AND source LIKE 'ip:127.0.0.1:%'"), 1);
	assert_int_equal(h_sql_int(db, "SELECT count(*) FROM gaps"), 0);

	/* its recording: a finished 24-bit FLAC in record_dir, named in the run and the log */
	log = h_slurp(errlog);
	if (strstr(log, "recording to ") == NULL || strstr(log, rec) == NULL)
		fail_msg("the daemon does not say where it records:\n%s", log);
	if (strstr(log, "READ LINE: -9"))	/* libiio's own words after our cancel: filtered */
		fail_msg("libiio's READ LINE reached the log:\n%s", log);
	free(log);
	assert_true(strncmp(rec, recdir, strlen(recdir)) == 0);
	assert_true(h_exists(rec));
	{
		char part[1300], sql[1500];
		SF_INFO info = { 0 };
		SNDFILE *sf = sf_open(rec, SFM_READ, &info);

		snprintf(part, sizeof(part), "%s.part", rec);
		assert_false(h_exists(part));
		assert_non_null(sf);
		assert_int_equal(info.format, SF_FORMAT_FLAC | SF_FORMAT_PCM_24);
		assert_int_equal(info.channels, 2);
		assert_int_equal(info.samplerate, 51200);
		assert_non_null(strstr(sf_get_string(sf, SF_STR_COMMENT),
				       "channel radial index=0 kind=acceleration sensitivity=10 "
				       "vpc=5.9604644775390625e-07 offset=0\n"));
		assert_string_equal(sf_get_string(sf, SF_STR_TITLE), "W-L");
		/* it holds the frames the session read: those of the run */
		assert_int_equal(info.frames, h_sql_int(db, "SELECT frames FROM runs WHERE id = 1"));
		sf_close(sf);
		snprintf(sql, sizeof(sql), "SELECT count(*) FROM runs WHERE id = 1 AND recording = '%s'", rec);
		assert_int_equal(h_sql_int(db, sql), 1);
	}
	/* replayed, it stores the session's run again (run 3), to its last frame */
	replay(rec, conf, "3");
	same_run(1, 3);
	assert_int_equal(h_same_rows(db, "SELECT accepted, rejected, frames FROM runs WHERE id = ?",
				     1, 3), 1);
	assert_int_equal(h_sql_int(db, "SELECT count(*) FROM hits WHERE run_id = 3"), 4);
}

static int lost_with_message;	/* device_lost events that carried the driver's own words */

/* Poll status until the session is stored; whether device_lost was seen. */
static bool watch_faults(int w, int *lost_events, int *back_events)
{
	char buf[4096];
	bool seen_lost = false;

	for (int i = 0; i < 4000; i++) {
		const char *l = h_next_line(w, buf, sizeof(buf), 20);

		if (strstr(l, "\"event\":\"device\",\"state\":\"device_lost\"")) {
			(*lost_events)++;
			lost_with_message += strstr(l, "\"message\":\"iio: ") != NULL &&
					     strstr(l, "device lost (") != NULL;
		}
		if (strstr(l, "\"event\":\"device\",\"state\":\"armed\""))
			(*back_events)++;
		if (strstr(l, "\"event\":\"stored\""))
			return seen_lost;
		if (strstr(request("{\"v\":1,\"cmd\":\"status\"}\n", buf, sizeof(buf)),
			   "\"state\":\"device_lost\""))
			seen_lost = true;
	}
	fail_msg("the session did not end");
	return false;
}

static void test_faults(void **state)
{
	char conf[600], errlog[600], fixture[600];
	/* frame 112640 (2.2 s) is in hit 2's record, 471040 (9.2 s) in hit 7's */
	char *faults[] = { "--realtime", "--drop-at", "112640", "--down", "1.0", "--stall-at",
			   "471040", "--stall-for", "3", NULL };
	int w, lost = 0, back = 0;
	long long run;

	(void)state;
	w = begin_session(faults, "faults", false,
			  (char *[]){ "start", "--wheel", "W-F", "--averages", "4", NULL }, conf, errlog);
	assert_true(watch_faults(w, &lost, &back));	/* status said device_lost meanwhile */
	close(w);
	assert_int_equal(lost, 2);
	assert_int_equal(back, 2);
	assert_int_equal(lost_with_message, 2);	/* the clients read why, not only the log */
	stop_daemon();
	{
		char *log = h_slurp(errlog);

		if (!strstr(log, "device lost") || !strstr(log, "reconnected"))
			fail_msg("the daemon's log:\n%s", log);
		if (strstr(log, "READ LINE: -9") || strstr(log, "READ INTEGER: -9"))
			fail_msg("libiio's READ LINE reached the log:\n%s", log);
		free(log);
	}
	run = h_sql_int(db, "SELECT max(id) FROM runs WHERE wheel = 'W-F'");
	assert_true(run > 0);
	/* the session completed: its target reached past both gaps */
	assert_int_equal(h_sql_int(db, "SELECT accepted FROM runs WHERE wheel = 'W-F'"), 4);
	assert_int_equal(h_sql_int(db, "SELECT count(*) FROM gaps g JOIN runs r ON r.id = g.run_id"
				  " WHERE r.wheel = 'W-F' AND g.kind = 'device_lost'"), 2);
	/* the hits across a gap, and only those, are data_gap: the 2nd and the 6th detected */
	assert_int_equal(h_sql_int(db, "SELECT count(*) FROM hits h JOIN runs r ON r.id = h.run_id"
				  " WHERE r.wheel = 'W-F' AND h.reason = 'data_gap' AND h.idx IN (2, 6)"), 2);
	{
		long long gap_hits = h_sql_int(db,
			"SELECT count(*) FROM hits h JOIN runs r ON r.id = h.run_id"
			" WHERE r.wheel = 'W-F' AND h.reason = 'data_gap'");
		long long spanning = h_sql_int(db,
			"SELECT count(DISTINCT h.idx) FROM hits h JOIN runs r ON r.id = h.run_id"
			" JOIN hit_records k ON k.run_id = h.run_id AND k.hit_idx = h.idx"
			" JOIN gaps g ON g.run_id = h.run_id"
			" WHERE r.wheel = 'W-F' AND g.sample_index > k.start_frame"
			" AND g.sample_index < k.start_frame + r.block");
		long long accepted_spanning = h_sql_int(db,
			"SELECT count(*) FROM hits h JOIN runs r ON r.id = h.run_id"
			" JOIN hit_records k ON k.run_id = h.run_id AND k.hit_idx = h.idx"
			" JOIN gaps g ON g.run_id = h.run_id"
			" WHERE r.wheel = 'W-F' AND h.status = 'accepted' AND g.sample_index > k.start_frame"
			" AND g.sample_index < k.start_frame + r.block");

		assert_int_equal(gap_hits, 2);
		assert_int_equal(spanning, 2);
		assert_int_equal(accepted_spanning, 0);
	}
	/* every accepted record is one of the replay's (all hits of the file), bit for bit */
	snprintf(fixture, sizeof(fixture), "%s/%s.flac", GEN_DIR, FIX);
	replay(fixture, conf, "0");
	{
		char sql[1024];
		long long full = h_sql_int(db, "SELECT max(id) FROM runs");

		snprintf(sql, sizeof(sql),
			 "SELECT count(*) FROM hits h JOIN hit_records k ON k.run_id = h.run_id"
			 " AND k.hit_idx = h.idx WHERE h.run_id = %lld AND h.status = 'accepted'"
			 " AND record_floats(k.data) NOT IN"
			 " (SELECT record_floats(data) FROM hit_records WHERE run_id = %lld)",
			 run, full);
		assert_int_equal(h_sql_int(db, sql), 0);
		snprintf(sql, sizeof(sql), "SELECT count(*) FROM hits WHERE run_id = %lld"
			 " AND status = 'accepted'", run);
		assert_int_equal(h_sql_int(db, sql), 4);
	}
	h_sim_stop(sim_pid);
	sim_pid = 0;
}

static double mono_s(void)
{
	struct timespec t;

	clock_gettime(CLOCK_MONOTONIC, &t);
	return (double)t.tv_sec + 1e-9 * (double)t.tv_nsec;
}

/*
 * SIGTERM while the device is lost (the simulator drops at 2.93 s, after
 * the second hit, and stays down): the daemon stops within seconds, and
 * stores the session as configured, with its two hits and the gap.
 */
static void test_sigterm_while_device_lost(void **state)
{
	char conf[600], errlog[600], buf[4096];
	char *faults[] = { "--realtime", "--drop-at", "150000", "--down", "600", NULL };
	int w, status;
	double t0;

	(void)state;
	w = begin_session(faults, "lost", false,
			  (char *[]){ "start", "--wheel", "W-T", "--averages", "0", NULL }, conf, errlog);
	h_wait_line(w, "\"event\":\"device\",\"state\":\"device_lost\"", 10000);
	request("{\"v\":1,\"cmd\":\"status\"}\n", buf, sizeof(buf));
	assert_non_null(strstr(buf, "\"state\":\"device_lost\",\"session\":{\"wheel\":\"W-T\","
				    "\"accepted\":2,\"rejected\":0"));
	assert_non_null(strstr(buf, "\"gaps\":1}"));
	t0 = mono_s();
	assert_int_equal(kill(daemon_pid, SIGTERM), 0);
	assert_int_equal(waitpid(daemon_pid, &status, 0), daemon_pid);
	daemon_pid = 0;
	assert_true(mono_s() - t0 < 5.0);	/* not stuck in a reconnection */
	assert_true(WIFEXITED(status) && WEXITSTATUS(status) == 0);
	close(w);
	h_sim_stop(sim_pid);
	sim_pid = 0;
	assert_int_equal(h_sql_int(db, "SELECT count(*) FROM runs WHERE wheel = 'W-T' AND accepted = 2"
				  " AND rejected = 0"), 1);
	assert_int_equal(h_sql_int(db, "SELECT count(*) FROM gaps g JOIN runs r ON r.id = g.run_id"
				  " WHERE r.wheel = 'W-T' AND g.kind = 'device_lost'"), 1);
	/* the gap comes after both hits' records, at a buffer's edge */
	assert_int_equal(h_sql_int(db, "SELECT g.sample_index FROM gaps g JOIN runs r ON r.id = g.run_id"
				  " WHERE r.wheel = 'W-T'") % 4096, 0);
	assert_true(h_sql_int(db, "SELECT g.sample_index FROM gaps g JOIN runs r ON r.id = g.run_id"
			      " WHERE r.wheel = 'W-T'") >= 2 * 51200 + 32768);
}

/* How many times needle occurs in s. */
static int occurrences(const char *s, const char *needle)
{
	int n = 0;

	for (const char *p = s; (p = strstr(p, needle)) != NULL; p += strlen(needle))
		n++;
	return n;
}

/* The watcher's lines until one holding needle; how many held count_me. */
static int count_until(int w, const char *count_me, const char *needle, int timeout_ms)
{
	char buf[4096];
	int n = 0;

	for (;;) {
		const char *l = h_next_line(w, buf, sizeof(buf), timeout_ms);

		if (l[0] == '\0')
			fail_msg("no line with %s", needle);
		if (strstr(l, count_me))
			n++;
		if (strstr(l, needle))
			return n;
	}
}

/*
 * The device comes back from a restart (at 2.93 s, after the second hit)
 * with twice the scale: the counts after it are not on the recording's
 * conversion. The session goes on: the hits after the change are rejected
 * as conversion_changed, the recording ends at the gap with the old
 * conversion, and replayed it gives the session's accepted hits, bit for
 * bit.
 */
static void test_reconnect_changed_scale(void **state)
{
	char conf[600], errlog[600], buf[4096], rec[1200], *log, *out;
	char *faults[] = { "--realtime", "--drop-at", "150000", "--down", "0.5", "--scale-after",
			   "0.0011920928955078125", NULL };
	long long gap, session;
	int w;

	(void)state;
	w = begin_session(faults, "scale", true,
			  (char *[]){ "start", "--wheel", "W-C", "--averages", "0", NULL }, conf, errlog);
	assert_int_equal(count_until(w, "\"status\":\"accepted\"", "\"state\":\"device_lost\"", 10000), 2);
	h_wait_line(w, "\"event\":\"device\",\"state\":\"armed\"", 10000);
	h_wait_line(w, "\"reason\":\"conversion_changed\"", 10000);	/* two hits after it */
	h_wait_line(w, "\"reason\":\"conversion_changed\"", 10000);
	assert_int_equal(impactctl(&out, (char *[]){ "stop", NULL }), 0);
	free(out);
	close(w);
	stop_daemon();
	h_sim_stop(sim_pid);
	sim_pid = 0;
	log = h_slurp(errlog);
	if (!strstr(log, "the conversion changed across the reconnection") ||
	    !strstr(log, "the recording ends there, and the hits after it are rejected"))
		fail_msg("the daemon's log:\n%s", log);
	/* libiio's own words about the buffer the driver cancelled do not reach it */
	if (strstr(log, "READ LINE: -9") || strstr(log, "READ INTEGER: -9"))
		fail_msg("libiio's READ LINE reached the log:\n%s", log);
	free(log);

	session = h_sql_int(db, "SELECT id FROM runs WHERE wheel = 'W-C'");
	gap = h_sql_int(db, "SELECT sample_index FROM gaps WHERE run_id = (SELECT id FROM runs"
			" WHERE wheel = 'W-C') AND kind = 'device_lost'");
	assert_true(gap > 2 * 51200);
	snprintf(buf, sizeof(buf), "SELECT count(*) FROM hits WHERE run_id = %lld AND sample_index > %lld"
		 " AND (status <> 'rejected' OR reason <> 'conversion_changed')", session, gap);
	assert_int_equal(h_sql_int(db, buf), 0);	/* every hit after the change, and only those */
	snprintf(buf, sizeof(buf), "SELECT count(*) FROM hits WHERE run_id = %lld AND sample_index > %lld",
		 session, gap);
	assert_true(h_sql_int(db, buf) >= 2);
	snprintf(buf, sizeof(buf), "SELECT count(*) FROM hits WHERE run_id = %lld AND sample_index < %lld"
		 " AND status = 'accepted'", session, gap);
	assert_int_equal(h_sql_int(db, buf), 2);
	snprintf(buf, sizeof(buf), "SELECT accepted FROM runs WHERE id = %lld", session);
	assert_int_equal(h_sql_int(db, buf), 2);

	/* the recording: the frames before the change, on the first conversion */
	{
		sqlite3 *h;
		sqlite3_stmt *st;
		SF_INFO info = { 0 };
		SNDFILE *sf;

		assert_int_equal(sqlite3_open_v2(db, &h, SQLITE_OPEN_READONLY, NULL), SQLITE_OK);
		assert_int_equal(sqlite3_prepare_v2(h, "SELECT recording FROM runs WHERE wheel = 'W-C'",
						    -1, &st, NULL), SQLITE_OK);
		assert_int_equal(sqlite3_step(st), SQLITE_ROW);
		snprintf(rec, sizeof(rec), "%s", (const char *)sqlite3_column_text(st, 0));
		sqlite3_finalize(st);
		sqlite3_close(h);
		sf = sf_open(rec, SFM_READ, &info);
		assert_non_null(sf);
		assert_int_equal(info.frames, gap);
		assert_non_null(strstr(sf_get_string(sf, SF_STR_COMMENT), "vpc=5.9604644775390625e-07 "));
		sf_close(sf);
	}
	/* replayed, it holds the session's accepted hits, bit for bit */
	replay(rec, conf, "0");
	assert_int_equal(h_same_rows(db, "SELECT idx, sample_index, time_s, status, reason"
				     " FROM hits WHERE run_id = ? AND status = 'accepted' ORDER BY idx",
				     session, session + 1), 2);
	assert_int_equal(h_same_rows(db, "SELECT k.hit_idx, k.data FROM hit_records k"
				     " JOIN hits h ON h.run_id = k.run_id AND h.idx = k.hit_idx"
				     " WHERE k.run_id = ? AND h.status = 'accepted'"
				     " ORDER BY k.hit_idx", session, session + 1), 2);
	assert_int_equal(h_same_rows(db, "SELECT accepted FROM runs WHERE id = ?", session, session + 1), 1);
}

/*
 * The device comes back without the axial channel: the status says
 * device_incompatible, the log says why once (not at every retry), and
 * SIGTERM stores the session with the hits before the loss.
 */
static void test_reconnect_incompatible(void **state)
{
	char conf[600], errlog[600], buf[4096], *log, *out;
	char *faults[] = { "--realtime", "--drop-at", "150000", "--down", "0.3", "--channels-after",
			   "1", NULL };
	int w;

	(void)state;
	w = begin_session(faults, "misfit", false,
			  (char *[]){ "start", "--wheel", "W-I", "--averages", "0", NULL }, conf, errlog);
	h_wait_line(w, "\"event\":\"device\",\"state\":\"device_incompatible\"", 10000);
	request("{\"v\":1,\"cmd\":\"status\"}\n", buf, sizeof(buf));
	assert_non_null(strstr(buf, "\"state\":\"device_incompatible\",\"session\":{\"wheel\":\"W-I\","
				    "\"accepted\":2,"));
	assert_int_equal(impactctl(&out, (char *[]){ "status", NULL }), 0);
	assert_int_equal(strncmp(out, "device_incompatible: wheel W-I, 2/all accepted", 46), 0);
	free(out);
	sleep(5);	/* two more tries at least, 2 s apart */
	close(w);
	stop_daemon();
	h_sim_stop(sim_pid);
	sim_pid = 0;
	log = h_slurp(errlog);
	if (occurrences(log, "does not fit the configuration") != 1 ||
	    !strstr(log, "[channel axial] index = 1: no input scan channel voltage1") ||
	    occurrences(log, "no input scan channel") != 1)
		fail_msg("the daemon's log:\n%s", log);
	free(log);
	assert_int_equal(h_sql_int(db, "SELECT accepted FROM runs WHERE wheel = 'W-I'"), 2);
}

/*
 * SIGTERM while a reconnection hangs inside libiio: the restarted host
 * accepts connections and never answers, which holds the context's
 * creation for libiio's 5 s. The daemon ends promptly all the same.
 */
static void test_sigterm_while_reconnect_hangs(void **state)
{
	char conf[600], errlog[600];
	char *faults[] = { "--realtime", "--drop-at", "150000", "--down", "600", "--silent-down", NULL };
	int w, status;
	double t0;

	(void)state;
	w = begin_session(faults, "hang", false,
			  (char *[]){ "start", "--wheel", "W-H", "--averages", "0", NULL }, conf, errlog);
	h_wait_line(w, "\"event\":\"device\",\"state\":\"device_lost\"", 10000);
	usleep(800000);		/* the first reconnection began after 200 ms and hangs */
	t0 = mono_s();
	assert_int_equal(kill(daemon_pid, SIGTERM), 0);
	assert_int_equal(waitpid(daemon_pid, &status, 0), daemon_pid);
	daemon_pid = 0;
	assert_true(mono_s() - t0 < 3.0);	/* not the 4.4 s left of libiio's 5 s */
	assert_true(WIFEXITED(status) && WEXITSTATUS(status) == 0);
	close(w);
	h_sim_stop(sim_pid);
	sim_pid = 0;
	assert_int_equal(h_sql_int(db, "SELECT accepted FROM runs WHERE wheel = 'W-H'"), 2);
}

/* impactd --check-config FILE asks the device: a channel it lacks is a session that cannot run. */
static void test_check_config_asks_the_device(void **state)
{
	char conf[600], err[600], out[600], exe[512], *text;
	char *argv[] = { exe, "--check-config", conf, NULL };
	char *sim[] = { "--realtime", NULL };
	int port;
	FILE *f;

	(void)state;
	write_counts();
	sim_pid = h_sim_start(counts, 2, sim, &port);
	snprintf(exe, sizeof(exe), "%s/impactd", BUILD_DIR);
	snprintf(conf, sizeof(conf), "%s/check.conf", dir);
	snprintf(err, sizeof(err), "%s/check.err", dir);
	snprintf(out, sizeof(out), "%s/check.out", dir);
	write_conf(conf, port, true);
	assert_int_equal(h_run(argv, out, err), 0);
	text = h_slurp(out);
	assert_non_null(strstr(text, "configuration is valid (checked against ip:127.0.0.1:"));
	free(text);
	f = fopen(conf, "a");
	fputs("\n[channel third]\nindex = 5\nsensitivity_mv_g = 10\n", f);
	fclose(f);
	assert_int_equal(h_run(argv, out, err), 1);
	text = h_slurp(err);
	if (!strstr(text, "[channel third] index = 5: no input scan channel voltage5") ||
	    !strstr(text, "valid, but a session cannot run with it"))
		fail_msg("impactd --check-config: %s", text);
	free(text);
	h_sim_stop(sim_pid);
	sim_pid = 0;
	/* the device away: valid, the device's side not checked, and said so */
	assert_int_equal(h_run(argv, out, err), 0);
	text = h_slurp(err);
	assert_non_null(strstr(text, "could not be reached, so its channels and rate are not checked"));
	free(text);
}

int main(void)
{
	const struct CMUnitTest tests[] = {
		cmocka_unit_test(test_session_equals_replay_and_recording),
		cmocka_unit_test(test_faults),
		cmocka_unit_test(test_sigterm_while_device_lost),
		cmocka_unit_test(test_reconnect_changed_scale),
		cmocka_unit_test(test_reconnect_incompatible),
		cmocka_unit_test(test_sigterm_while_reconnect_hangs),
		cmocka_unit_test(test_check_config_asks_the_device),
	};

	return cmocka_run_group_tests_name("live", tests, setup, teardown);
}
