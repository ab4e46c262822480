/*
 * test_ctlproto.c - the control protocol's request parser: each command,
 * each error with the byte it names, an independent encoder's round trip,
 * and a bounded mutation fuzz over exact-length heap copies (so ASan sees
 * any read past the length).
 */
#include "harness.h"

#include "ctlproto.h"

#include <errno.h>
#include <stdio.h>
#include <stdlib.h>
#include <string.h>

/* parse a NUL-terminated line from an exact-length heap copy */
static int parse(const char *line, struct ctl_request *req, char *err, size_t errlen)
{
	size_t n = strlen(line);
	char *copy = malloc(n ? n : 1);
	int rc;

	assert_non_null(copy);
	memcpy(copy, line, n);
	rc = ctl_parse(copy, n, req, err, errlen);
	free(copy);
	return rc;
}

static void expect_error(const char *line, const char *needle)
{
	struct ctl_request req;
	char err[256];
	int rc = parse(line, &req, err, sizeof(err));

	if (rc != -EINVAL)
		fail_msg("'%s': rc %d, expected -EINVAL", line, rc);
	if (!strstr(err, needle))
		fail_msg("'%s': error '%s' does not say '%s'", line, err, needle);
}

static void test_commands(void **s)
{
	static const struct { const char *line; enum ctl_cmd cmd; } ok[] = {
		{ "{\"v\":1,\"cmd\":\"status\"}", CTL_STATUS },
		{ " { \"cmd\" : \"stop\" , \"v\" : 1 } ", CTL_STOP },
		{ "{\"v\":1,\"cmd\":\"abort\"}", CTL_ABORT },
		{ "{\"v\":1,\"cmd\":\"watch\"}", CTL_WATCH },
		{ "{\"v\":1,\"cmd\":\"accept-last\"}", CTL_ACCEPT_LAST },
		{ "{\"v\":1,\"cmd\":\"reject-last\",\"why\":[1,2]}", -1 },	/* nested: refused */
		{ "{\"v\":1.0,\"cmd\":\"reject-last\",\"future\":null}", CTL_REJECT_LAST },
	};
	struct ctl_request req;
	char err[256];

	(void)s;
	for (size_t i = 0; i < sizeof(ok) / sizeof(ok[0]); i++) {
		int rc = parse(ok[i].line, &req, err, sizeof(err));

		if ((int)ok[i].cmd < 0) {
			assert_int_equal(rc, -EINVAL);
			assert_non_null(strstr(err, "nested"));
			continue;
		}
		if (rc != 0)
			fail_msg("'%s': %s", ok[i].line, err);
		assert_int_equal(req.cmd, ok[i].cmd);
		assert_int_equal(req.version, 1);
		assert_non_null(strstr(ok[i].line, ctl_cmd_name(req.cmd)));
	}
	assert_string_equal(ctl_cmd_name(CTL_ACCEPT_LAST), "accept-last");
	assert_string_equal(ctl_cmd_name((enum ctl_cmd)99), "?");
	/* accept and reject name the hit */
	assert_int_equal(parse("{\"v\":1,\"cmd\":\"reject\",\"index\":2}", &req, err, sizeof(err)), 0);
	assert_int_equal(req.cmd, CTL_REJECT);
	assert_int_equal(req.index, 2);
	assert_int_equal(parse("{\"v\":1,\"cmd\":\"accept\",\"index\":17}", &req, err, sizeof(err)), 0);
	assert_int_equal(req.cmd, CTL_ACCEPT);
	assert_int_equal(req.index, 17);
	expect_error("{\"v\":1,\"cmd\":\"accept\"}", "accept needs the hit's \"index\"");
	expect_error("{\"v\":1,\"cmd\":\"reject\",\"index\":0}", "\"index\" must be a hit's number");
	expect_error("{\"v\":1,\"cmd\":\"reject\",\"index\":1.5}", "\"index\" must be a hit's number");
	expect_error("{\"v\":1,\"cmd\":\"reject\",\"index\":\"2\"}", "\"index\" must be a hit's number");
}

static void test_start_fields(void **s)
{
	struct ctl_request req;
	char err[256];

	(void)s;
	assert_int_equal(parse("{\"v\":1,\"cmd\":\"start\",\"wheel\":\"W-17\",\"operator\":\"A. N\\u00f6\"}",
			       &req, err, sizeof(err)), -EINVAL);	/* non-ASCII escape */
	assert_non_null(strstr(err, "ASCII"));
	assert_int_equal(parse("{\"v\":1,\"cmd\":\"start\",\"wheel\":\"W-17\",\"operator\":\"Ann \\\"Q\\\"\","
			       "\"averages\":12,\"notes\":\"tab\\there\\/\\u0041\"}", &req, err, sizeof(err)), 0);
	assert_int_equal(req.cmd, CTL_START);
	assert_string_equal(req.wheel, "W-17");
	assert_string_equal(req.operator_, "Ann \"Q\"");
	assert_string_equal(req.notes, "tab\there/A");
	assert_int_equal(req.averages, 12);
	/* averages absent: 0, the configuration's */
	assert_int_equal(parse("{\"v\":1,\"cmd\":\"start\",\"wheel\":\"x\"}", &req, err, sizeof(err)), 0);
	assert_int_equal(req.averages, 0);
	assert_string_equal(req.operator_, "");
	assert_int_equal(parse("{\"v\":1,\"cmd\":\"start\",\"wheel\":\"x\",\"averages\":1e2}", &req, err,
			       sizeof(err)), 0);
	assert_int_equal(req.averages, 100);
}

static void test_errors(void **s)
{
	struct ctl_request req;
	char err[256], big[CTL_MAX_LINE + 2];

	(void)s;
	expect_error("", "at byte 0: a request is a JSON object");
	expect_error("[1]", "a request is a JSON object");
	expect_error("{\"v\":1,\"cmd\":\"start\"}", "start needs a \"wheel\"");
	expect_error("{\"v\":1,\"cmd\":\"start\",\"wheel\":\"\"}", "start needs a \"wheel\"");
	expect_error("{\"cmd\":\"status\"}", "\"v\" (the protocol version) is missing");
	expect_error("{\"v\":2,\"cmd\":\"status\"}", "protocol version 2 is not spoken here");
	expect_error("{\"v\":\"1\",\"cmd\":\"status\"}", "\"v\" must be a whole number");
	expect_error("{\"v\":1.5,\"cmd\":\"status\"}", "\"v\" must be a whole number");
	expect_error("{\"v\":1}", "\"cmd\" is missing");
	expect_error("{\"v\":1,\"cmd\":\"frob\"}", "unknown command 'frob'");
	expect_error("{\"v\":1,\"cmd\":7}", "\"cmd\" must be a string");
	expect_error("{\"v\":1,\"cmd\":\"status\"", "at byte 21: expected ',' or '}'");
	expect_error("{\"v\":1,\"cmd\":\"status\"} x", "at byte 23: text after the object");
	expect_error("{\"v\":1,\"cmd\":\"stat", "the string is not closed");
	expect_error("{\"v\" 1}", "at byte 5: expected ':' after \"v\"");
	expect_error("{\"v\":}", "at byte 5: expected a value");
	expect_error("{v:1}", "at byte 1: expected a string");
	expect_error("{\"v\":1,\"cmd\":\"a\\qb\"}", "an unknown escape");
	expect_error("{\"v\":1,\"cmd\":\"a\\u12\"}", "a bad \\u escape");
	expect_error("{\"v\":1,\"cmd\":\"a\\u0000\"}", "only ASCII");
	expect_error("{\"v\":1,\"cmd\":\"a\tb\"}", "a control character inside a string");
	expect_error("{\"v\":1,\"cmd\":\"start\",\"wheel\":\"w\",\"averages\":-1}", "\"averages\" must be");
	expect_error("{\"v\":1,\"cmd\":\"start\",\"wheel\":\"w\",\"averages\":100001}", "\"averages\" must be");
	expect_error("{\"v\":1,\"cmd\":\"start\",\"wheel\":\"w\",\"averages\":2.5}", "\"averages\" must be");
	expect_error("{\"v\":1,\"cmd\":\"start\",\"wheel\":\"w\",\"averages\":\"3\"}", "\"averages\" must be");
	expect_error("{\"v\":1,\"cmd\":\"start\",\"wheel\":{}}", "nested values");
	/* numbers outside RFC 8259's grammar */
	expect_error("{\"v\":01,\"cmd\":\"status\"}", "'01' is not a JSON number");
	expect_error("{\"v\":+1,\"cmd\":\"status\"}", "'+1' is not a JSON number");
	expect_error("{\"v\":1.,\"cmd\":\"status\"}", "'1.' is not a JSON number");
	expect_error("{\"v\":.5,\"cmd\":\"status\"}", "'.5' is not a JSON number");
	expect_error("{\"v\":1e,\"cmd\":\"status\"}", "'1e' is not a JSON number");
	expect_error("{\"v\":-,\"cmd\":\"status\"}", "'-' is not a JSON number");
	expect_error("{\"v\":1e999,\"cmd\":\"status\"}", "'1e999' is not a JSON number");
	expect_error("{\"v\":nan,\"cmd\":\"status\"}", "expected a value");
	expect_error("{\"v\":tru,\"cmd\":\"status\"}", "expected a value");
	{
		/* a string value one byte over CTL_MAX_TEXT - 1 */
		char line[600];
		int n = snprintf(line, sizeof(line), "{\"v\":1,\"cmd\":\"start\",\"wheel\":\"");

		memset(line + n, 'w', CTL_MAX_TEXT);
		strcpy(line + n + CTL_MAX_TEXT, "\"}");
		expect_error(line, "a string longer than 255 bytes");
		line[n + CTL_MAX_TEXT - 1] = '"';
		strcpy(line + n + CTL_MAX_TEXT, "}");
		assert_int_equal(parse(line, &req, err, sizeof(err)), 0);
		assert_int_equal(strlen(req.wheel), CTL_MAX_TEXT - 1);
	}
	memset(big, ' ', sizeof(big));
	assert_int_equal(ctl_parse(big, CTL_MAX_LINE + 1, &req, err, sizeof(err)), -E2BIG);
	assert_non_null(strstr(err, "longer than 4096 bytes"));
	/* a tiny error buffer is filled and terminated, never overrun */
	{
		char tiny[8];

		assert_int_equal(parse("{\"v\":9,\"cmd\":\"status\"}", &req, tiny, sizeof(tiny)), -EINVAL);
		assert_int_equal(strlen(tiny), sizeof(tiny) - 1);
	}
}

/* ---- independent encoder: random requests, encoded here, parsed back --- */

static unsigned long long rng = 0x9e3779b97f4a7c15ull;

static unsigned rnd(unsigned n)
{
	rng ^= rng << 13, rng ^= rng >> 7, rng ^= rng << 17;
	return (unsigned)(rng % n);
}

/* JSON-encode s into out, escaping randomly among the legal spellings */
static size_t encode(char *out, const char *s)
{
	size_t n = 0;

	out[n++] = '"';
	for (; *s; s++) {
		unsigned char c = (unsigned char)*s;

		if (c == '"' || c == '\\')
			n += (size_t)sprintf(out + n, rnd(2) ? "\\%c" : "\\u%04X", c);
		else if (c < 0x20 || rnd(8) == 0)
			n += (size_t)sprintf(out + n, rnd(2) ? "\\u%04x" : "\\u%04X", c);
		else if (c == '/' && rnd(2))
			n += (size_t)sprintf(out + n, "\\/");
		else
			out[n++] = (char)c;
	}
	out[n++] = '"';
	return n;
}

static void random_text(char *s, size_t max)
{
	size_t len = rnd((unsigned)max);

	for (size_t i = 0; i < len; i++)
		s[i] = (char)(1 + rnd(127));
	s[len] = '\0';
}

static void test_round_trip(void **s)
{
	(void)s;
	for (int iter = 0; iter < 20000; iter++) {
		char wheel[CTL_MAX_TEXT], oper[CTL_MAX_TEXT], notes[CTL_MAX_TEXT];
		char line[CTL_MAX_LINE * 2];
		const char *ws[] = { "", " ", "\t", "\r\n ", };
		int averages = (int)rnd(100001);
		struct ctl_request req;
		char err[256];
		size_t n = 0;
		int rc;

		random_text(wheel, 60);
		if (!wheel[0])
			strcpy(wheel, "W");
		random_text(oper, 40);
		random_text(notes, 200);
		n += (size_t)sprintf(line + n, "%s{%s\"v\"%s:%s1,", ws[rnd(4)], ws[rnd(4)], ws[rnd(4)],
				     ws[rnd(4)]);
		n += (size_t)sprintf(line + n, "\"notes\":");
		n += encode(line + n, notes);
		n += (size_t)sprintf(line + n, ",%s\"wheel\"%s:", ws[rnd(4)], ws[rnd(4)]);
		n += encode(line + n, wheel);
		n += (size_t)sprintf(line + n, ",\"operator\":");
		n += encode(line + n, oper);
		n += (size_t)sprintf(line + n, rnd(2) ? ",\"averages\":%d" : ",\"averages\":%d.0e0", averages);
		n += (size_t)sprintf(line + n, ",\"cmd\":\"start\"%s}%s", ws[rnd(4)], ws[rnd(4)]);
		line[n] = '\0';
		rc = parse(line, &req, err, sizeof(err));
		if (n > CTL_MAX_LINE) {
			assert_int_equal(rc, -E2BIG);
			continue;
		}
		if (rc != 0)
			fail_msg("iteration %d: '%s': %s", iter, line, err);
		assert_int_equal(req.cmd, CTL_START);
		assert_string_equal(req.wheel, wheel);
		assert_string_equal(req.operator_, oper);
		assert_string_equal(req.notes, notes);
		assert_int_equal(req.averages, averages);
	}
}

/*
 * Mutation fuzz: flip, insert, delete and splice bytes of valid requests;
 * every result must be 0, -EINVAL with a message, or -E2BIG, and a success
 * must carry a known command with terminated strings.
 */
static void fuzz_one(const char *data, size_t n)
{
	char *copy = malloc(n ? n : 1);
	struct ctl_request req;
	char err[128];
	int rc;

	assert_non_null(copy);
	memcpy(copy, data, n);
	memset(err, 'X', sizeof(err));
	rc = ctl_parse(copy, n, &req, err, sizeof(err));
	free(copy);
	assert_non_null(memchr(err, '\0', sizeof(err)));
	if (rc == 0) {
		assert_true((unsigned)req.cmd <= CTL_REJECT_LAST);
		assert_non_null(memchr(req.wheel, '\0', sizeof(req.wheel)));
		assert_non_null(memchr(req.operator_, '\0', sizeof(req.operator_)));
		assert_non_null(memchr(req.notes, '\0', sizeof(req.notes)));
		assert_int_equal(req.version, CTL_VERSION);
		assert_true(req.cmd != CTL_START || req.wheel[0] != '\0');
		assert_true(req.averages >= 0 && req.averages <= 100000);
	} else {
		assert_true(rc == -EINVAL || rc == -E2BIG);
		assert_true(err[0] != '\0');
	}
}

static void test_fuzz(void **s)
{
	static const char *seeds[] = {
		"{\"v\":1,\"cmd\":\"status\"}",
		"{\"v\":1,\"cmd\":\"start\",\"wheel\":\"W-17\",\"operator\":\"ann\",\"averages\":10,"
		"\"notes\":\"a\\\"b\\u0041\"}",
		"{\"v\":1,\"cmd\":\"reject-last\",\"x\":true,\"y\":false,\"z\":null,\"n\":-1.5e3}",
	};
	const char *it = getenv("CTL_FUZZ_ITERATIONS");
	long iterations = it ? atol(it) : 200000;
	char buf[CTL_MAX_LINE + 64];

	(void)s;
	for (long i = 0; i < iterations; i++) {
		const char *seed = seeds[rnd(3)];
		size_t n = strlen(seed);

		memcpy(buf, seed, n);
		for (unsigned m = 1 + rnd(4); m > 0; m--) {
			size_t at = n ? rnd((unsigned)n) : 0;

			switch (rnd(5)) {
			case 0: buf[at] = (char)rnd(256); break;
			case 1:
				if (n < sizeof(buf) - 1) {
					memmove(buf + at + 1, buf + at, n - at);
					buf[at] = "{}[]\":,\\ u0e-."[rnd(15)];
					n++;
				}
				break;
			case 2:
				if (n) {
					memmove(buf + at, buf + at + 1, n - at - 1);
					n--;
				}
				break;
			case 3: n = at; break;	/* truncate */
			default: {
				const char *other = seeds[rnd(3)];
				size_t from = rnd((unsigned)strlen(other)), k = strlen(other) - from;

				if (at + k < sizeof(buf)) {
					memcpy(buf + at, other + from, k);
					n = at + k > n ? at + k : n;
				}
			}
			}
		}
		fuzz_one(buf, n);
	}
	/* pure noise of every length up to the limit and just past it */
	for (size_t n = 0; n <= CTL_MAX_LINE + 1; n += 1 + rnd(64)) {
		for (size_t k = 0; k < n; k++)
			buf[k] = (char)rnd(256);
		fuzz_one(buf, n);
	}
}

int main(void)
{
	const struct CMUnitTest tests[] = {
		cmocka_unit_test(test_commands),
		cmocka_unit_test(test_start_fields),
		cmocka_unit_test(test_errors),
		cmocka_unit_test(test_round_trip),
		cmocka_unit_test(test_fuzz),
	};

	return cmocka_run_group_tests(tests, NULL, NULL);
}
