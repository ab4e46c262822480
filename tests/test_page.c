/*
 * test_page.c - the live view in a real browser: the daemon reads the
 * loopback iiod simulator playing a recording with a double hit (3) and an
 * overload (5) as a device; headless Chromium loads the page (www/) from
 * the daemon, and its rendered DOM holds, idle, the device's live level,
 * and then, in a session started through the page's API with its own
 * settings, every hit so far with the verdict the daemon gives it, both
 * charts drawn, and the progress impactctl status prints. Then
 * hit 2 is rejected and the double hit accepted through the HTTP API, and
 * the stored run's spectrum is the average of the records those verdicts
 * select, bit for bit.
 */
#include "harness.h"

#include <arpa/inet.h>
#include <netinet/in.h>
#include <signal.h>
#include <stdbool.h>
#include <stdio.h>
#include <stdlib.h>
#include <string.h>
#include <sys/socket.h>
#include <unistd.h>

static struct h_daemon dm;
static char sock[600], conf[600], db[600], url[256], token[80];
static int port, pid;

static int http(const char *method, const char *path, const char *tok, char **body)
{
	return h_http(port, method, path, tok, body);
}

static int ctl(char **out, char **err, char *const args[])
{
	return h_impactctl(sock, h_dir, out, err, args);
}

static int sim_pid;

/* The fixture played by the loopback iiod simulator, from its start at each buffer opened. */
static int setup(void **state)
{
	char counts[700];
	int rc, sport;

	h_dir_setup(state);
	snprintf(counts, sizeof(counts), "%s/counts.bin", h_dir);
	h_fixture_counts("wheel_2acc_51k2.flac", 2, counts);
	sim_pid = h_sim_start(counts, 2, (char *[]){ "--realtime", "--rewind", NULL }, &sport);
	rc = h_page_daemon_iio(&dm, "wheel_2acc_51k2", sport);
	memcpy(sock, dm.sock, sizeof(sock)), memcpy(conf, dm.conf, sizeof(conf));
	memcpy(db, dm.db, sizeof(db)), memcpy(url, dm.url, sizeof(url));
	memcpy(token, dm.token, sizeof(token));
	port = dm.port, pid = dm.pid;
	return rc;
}

static int teardown(void **state)
{
	h_kill(pid);
	h_sim_stop(sim_pid);
	return h_dir_teardown(state);
}

static int count(const char *text, const char *needle)
{
	int n = 0;

	for (const char *p = text; (p = strstr(p, needle)) != NULL; p++)
		n++;
	return n;
}

/* The page as headless Chromium rendered it: the state, once. */
static char *render(void)
{
	char page[400];

	snprintf(page, sizeof(page), "%s?token=%s&snapshot", url, token);
	return h_browser_dom(page);
}

/*
 * Idle, the page shows the device's live level: once the daemon reads it
 * (impactctl level has a full second), the page drew the scope with the
 * whole second of both channels, their peaks against full scale, and
 * offers the configuration's channels for the trigger.
 */
static void idle_page(void)
{
	char *out, *err, *dom, *at;
	bool full = false;

	for (int i = 0; i < 60 && !full; i++) {
		assert_int_equal(ctl(&out, &err, (char *[]){ "level", NULL }), 0);
		full = strstr(out, "\"source\":\"idle\"") && strstr(out, "\"points\":100,");
		free(out), free(err);
		if (!full)
			usleep(50000);
	}
	assert_true(full);
	dom = render();
	assert_non_null(at = strstr(dom, "<section id=\"level\""));
	assert_non_null(strstr(at, "data-source=\"idle\""));
	assert_non_null(strstr(at, "data-points=\"100\""));
	assert_non_null(strstr(at, "class=\"uplot"));
	assert_non_null(strstr(dom, "level, last second (idle)"));
	assert_non_null(strstr(dom, "trigger level (radial, 20 m/s^2)"));
	for (int k = 0; k < 2; k++) {
		char key[64];

		snprintf(key, sizeof(key), "data-channel=\"%s\">%s", k ? "axial" : "radial",
			 k ? "axial" : "radial");
		assert_non_null(at = strstr(dom, key));
		assert_non_null(strstr(at, "% of full scale"));
		snprintf(key, sizeof(key), "<option value=\"%s\">", k ? "axial" : "radial");
		assert_non_null(strstr(dom, key));
	}
	assert_non_null(strstr(dom, "<span id=\"session\">no session</span>"));
	free(dom);
}

static void test_page_in_a_browser(void **s)
{
	char *out, *err, *dom, *body, want[160], *prog;
	int w, rows, a, r, a2, r2, accepted[32], n = 0;
	long long run;

	(void)s;
	w = h_ctl_connect(sock, "{\"v\":1,\"cmd\":\"watch\"}\n");
	h_wait_line(w, "\"watching\":true", 5000);
	idle_page();
	/* the page's start: the wheel, the operator, a setting; refusals carry the daemon's words */
	assert_int_equal(http("POST", "/api/start?wheel=W-PAGE&operator=ann&averages=40", NULL, &body), 403);
	free(body);
	assert_int_equal(http("POST", "/api/start?operator=ann", token, &body), 400);
	assert_non_null(strstr(body, "start needs a \\\"wheel\\\""));
	free(body);
	assert_int_equal(http("POST", "/api/start?wheel=W-PAGE&window=hann", token, &body), 409);
	assert_non_null(strstr(body, "window: "));
	free(body);
	assert_int_equal(http("POST", "/api/start?wheel=W-PAGE&operator=ann&averages=40", token, &body), 200);
	assert_non_null(strstr(body, "\"ok\":true,\"state\":\"armed\",\"wheel\":\"W-PAGE\",\"target\":40"));
	free(body);
	assert_int_equal(http("POST", "/api/start?wheel=W-OTHER", token, &body), 409);
	assert_non_null(strstr(body, "a session for wheel W-PAGE is running"));
	free(body);
	h_wait_line(w, "\"event\":\"hit\",\"index\":5,", 30000);	/* the overload is in */

	dom = render();
	rows = count(dom, "<tr class=\"hit");
	assert_true(rows >= 5);
	for (int i = 1; i <= rows; i++) {	/* each row says what the daemon says of its hit */
		char key[64], verdict[40], *row, *v;

		assert_int_equal(http("GET", (snprintf(key, sizeof(key), "/api/hit?index=%d", i), key),
				      NULL, &body), 200);
		assert_non_null(v = strstr(body, "\"verdict\":\""));
		sscanf(v + 11, "%39[^\"]", verdict);
		free(body);
		snprintf(key, sizeof(key), "data-index=\"%d\"", i);
		assert_non_null(row = strstr(dom, key));
		snprintf(want, sizeof(want), "<td class=\"verdict\">%s</td>", verdict);
		assert_non_null(strstr(row, want));
		if (i == 3)
			assert_string_equal(verdict, "double_hit");
		if (i == 5)
			assert_string_equal(verdict, "overload");
	}
	assert_true(count(dom, "class=\"uplot") >= 2);	/* the signal and the spectrum */
	assert_true(count(dom, "<canvas") >= 2);
	assert_non_null(strstr(dom, "% of full scale"));
	/* the progress as impactctl status says it, for the hits the page had */
	assert_non_null(prog = strstr(dom, "<span id=\"progress\">"));
	assert_int_equal(sscanf(prog, "<span id=\"progress\">%d/40 accepted, %d rejected", &a, &r), 2);
	assert_int_equal(a + r, rows);
	assert_int_equal(ctl(&out, &err, (char *[]){ "status", NULL }), 0);
	assert_non_null(prog = strstr(out, "wheel W-PAGE, "));
	assert_int_equal(sscanf(prog, "wheel W-PAGE, %d/40 accepted, %d rejected", &a2, &r2), 2);
	assert_true(a2 + r2 >= a + r && a2 >= a);
	free(out), free(err);
	free(dom);

	/* the overload cannot be accepted: the refusal names the clipped channel */
	assert_int_equal(http("POST", "/api/accept?index=5", token, &body), 409);
	if (!strstr(body, "hit 5 is clipped: ") || !strstr(body, "% of full scale"))
		fail_msg("accept 5: %s", body);
	free(body);
	assert_int_equal(ctl(&out, &err, (char *[]){ "accept", "5", NULL }), 1);
	assert_non_null(strstr(err, "accept: hit 5 is clipped: "));
	free(out), free(err);
	/* through the HTTP API: reject hit 2, accept the double hit */
	assert_int_equal(http("POST", "/api/reject?index=2", token, &body), 200);
	assert_non_null(strstr(body, "\"index\":2,\"status\":\"rejected\""));
	free(body);
	assert_int_equal(http("POST", "/api/accept?index=3", token, &body), 200);
	free(body);
	assert_int_equal(http("POST", "/api/stop", token, &body), 200);
	assert_non_null(strstr(body, "\"state\":\"stopping\""));
	free(body);
	h_wait_line(w, "\"event\":\"stored\"", 20000);
	close(w);
	run = h_sql_int(db, "SELECT max(id) FROM runs WHERE wheel = 'W-PAGE' AND operator = 'ann'");
	assert_true(run > 0);
	for (int i = 1; i < 32; i++) {
		char sql[160];

		snprintf(sql, sizeof(sql), "SELECT count(*) FROM hits WHERE run_id = %lld AND idx = %d"
			 " AND status = 'accepted'", run, i);
		if (h_sql_int(db, sql) == 1)
			accepted[n++] = i;
	}
	assert_true(n >= 3 && accepted[0] == 1 && accepted[1] == 3);
	h_spectrum_is_average_of(db, conf, run, accepted, n);
}

int main(void)
{
	const struct CMUnitTest tests[] = {
		cmocka_unit_test(test_page_in_a_browser),
	};

	signal(SIGPIPE, SIG_IGN);
	return cmocka_run_group_tests_name("page", tests, setup, teardown);
}
