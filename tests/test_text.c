/*
 * test_text.c - the text people type, and how the writers escape what
 * they cannot pass: text_check's refusals, UTF-8 sequence lengths against
 * the Unicode rules, JSON strings that stay valid UTF-8, and log lines that
 * no text can break.
 */
#include "harness.h"

#include "json.h"
#include "log.h"
#include "text.h"

#include <errno.h>
#include <math.h>
#include <stdio.h>
#include <stdlib.h>
#include <string.h>

static void expect_refused(const char *s, size_t max, const char *why)
{
	char got[96];

	assert_int_equal(text_check(s, max, got, sizeof(got)), -EINVAL);
	if (strstr(got, why) == NULL)
		fail_msg("text_check: '%s' lacks '%s'", got, why);
}

static void test_text_check(void **s)
{
	char why[96], id[200];

	(void)s;
	assert_int_equal(text_check("W-17", TEXT_WHEEL_MAX, why, sizeof(why)), 0);
	assert_int_equal(text_check("Radsatz Nr. 4 \xc3\xa4\xe2\x82\xac\xf0\x9f\x9a\x86", TEXT_WHEEL_MAX, why,
				    sizeof(why)), 0);	/* a, the euro sign, a train: 2, 3, 4 bytes */
	assert_int_equal(text_check("", TEXT_WHEEL_MAX, why, sizeof(why)), 0);
	memset(id, 'w', sizeof(id));
	id[127] = '\0';
	assert_int_equal(text_check(id, TEXT_WHEEL_MAX, why, sizeof(why)), 0);	/* the limit itself */
	id[127] = 'w';
	id[128] = '\0';
	expect_refused(id, TEXT_WHEEL_MAX, "longer than 127 bytes");
	expect_refused("a\nb", TEXT_WHEEL_MAX, "control character (byte 0x0a at 1)");
	expect_refused("\x1b[2J", TEXT_WHEEL_MAX, "control character (byte 0x1b at 0)");
	expect_refused("a\x7f", TEXT_WHEEL_MAX, "control character (byte 0x7f at 1)");
	expect_refused("\xff\xfe", TEXT_WHEEL_MAX, "not valid UTF-8 (at byte 0)");
	expect_refused("ok\xc3", TEXT_WHEEL_MAX, "not valid UTF-8 (at byte 2)");	/* cut short */
}

/* Sequence lengths: the ranges of RFC 3629 (overlongs, surrogates, past U+10FFFF refused). */
static void test_utf8_lengths(void **s)
{
	static const struct { const char *seq; size_t len; } cases[] = {
		{ "A", 1 }, { "\xc2\x80", 2 }, { "\xdf\xbf", 2 }, { "\xe0\xa0\x80", 3 },
		{ "\xef\xbf\xbd", 3 }, { "\xf0\x90\x80\x80", 4 }, { "\xf4\x8f\xbf\xbf", 4 },
		{ "\xc0\xaf", 0 },		/* overlong '/' */
		{ "\xc1\xbf", 0 },		/* overlong */
		{ "\xe0\x80\xaf", 0 },		/* overlong, 3 bytes */
		{ "\xed\xa0\x80", 0 },		/* a surrogate, U+D800 */
		{ "\xf4\x90\x80\x80", 0 },	/* U+110000 */
		{ "\xf5\x80\x80\x80", 0 },
		{ "\x80", 0 },			/* a lone continuation byte */
		{ "\xe2\x82", 0 },		/* cut short */
	};

	(void)s;
	for (size_t i = 0; i < sizeof(cases) / sizeof(cases[0]); i++)
		if (text_utf8_len((const unsigned char *)cases[i].seq) != cases[i].len)
			fail_msg("case %zu: length %zu, expected %zu", i,
				 text_utf8_len((const unsigned char *)cases[i].seq), cases[i].len);
}

static char *json_of(const char *in)
{
	static char buf[256];
	FILE *f = fmemopen(buf, sizeof(buf), "w");

	json_str(f, in);
	fputc('\0', f);
	fclose(f);
	return buf;
}

static void test_json_strings(void **s)
{
	(void)s;
	assert_string_equal(json_of("W-17"), "\"W-17\"");
	assert_string_equal(json_of("a\"b\\c"), "\"a\\\"b\\\\c\"");
	assert_string_equal(json_of("a\nb\x1b"), "\"a\\u000ab\\u001b\"");
	assert_string_equal(json_of("\xc3\xa4"), "\"\xc3\xa4\"");	/* UTF-8 passes */
	assert_string_equal(json_of("\xff\xfe"), "\"\\ufffd\\ufffd\"");	/* not UTF-8: replaced */
	assert_string_equal(json_of("x\xc3"), "\"x\\ufffd\"");
}

static void test_log_lines_cannot_be_forged(void **s)
{
	const char *err;

	(void)s;
	log_init("impactd");
	h_stderr_begin();
	log_info("session for wheel %s", "W\nimpactd: session stored as run 99");
	err = h_stderr_end();
	assert_non_null(strstr(err, "session for wheel W?impactd: session stored as run 99\n"));
	assert_null(strchr(err, '\n') == err + strlen(err) - 1 ? NULL : "two lines");
}

/* A number as written: the fewest digits that read back as it, for values of every size. */
static void test_numbers_as_written(void **s)
{
	static const struct { double x; const char *want; } t[] = {
		{ 0.004, "0.004" }, { 10, "10" }, { 51200, "51200" }, { 0.1 + 0.2, "0.30000000000000004" },
		{ 1e-7, "1e-07" }, { -2.5, "-2.5" }, { 1.0 / 3, "0.3333333333333333" },
	};
	char b[32];
	unsigned r = 12345;

	(void)s;
	for (size_t i = 0; i < sizeof(t) / sizeof(t[0]); i++)
		assert_string_equal(text_number(b, sizeof(b), t[i].x), t[i].want);
	for (int i = 0; i < 10000; i++) {	/* any double reads back exactly, in at most 17 digits */
		double x;

		r = r * 1103515245u + 12345u;
		x = ldexp((double)(r >> 8) / (1 << 24), (int)(r % 60) - 30) * ((r & 1) ? -1 : 1);
		text_number(b, sizeof(b), x);
		assert_true(strtod(b, NULL) == x);
	}
	assert_string_equal(text_number(b, 4, 0.30000000000000004), "0.3");	/* cut to its room */
}

int main(void)
{
	const struct CMUnitTest tests[] = {
		cmocka_unit_test(test_text_check),
		cmocka_unit_test(test_utf8_lengths),
		cmocka_unit_test(test_json_strings),
		cmocka_unit_test(test_log_lines_cannot_be_forged),
		cmocka_unit_test(test_numbers_as_written),
	};

	return cmocka_run_group_tests_name("text", tests, NULL, NULL);
}
