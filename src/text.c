/*
 * text.c - the text people type (see text.h).
 */
#include "text.h"

#include <errno.h>
#include <math.h>
#include <stdio.h>
#include <stdlib.h>
#include <string.h>

int text_is_control(unsigned char c)
{
	return c < 0x20 || c == 0x7f;
}

void text_scrub(char *s, size_t n)
{
	for (size_t i = 0; i < n; i++)
		if (text_is_control((unsigned char)s[i]))
			s[i] = '?';
}

size_t text_utf8_len(const unsigned char *s)
{
	size_t n;
	unsigned int cp;

	if (s[0] < 0x80)
		return 1;
	if (s[0] >= 0xc2 && s[0] <= 0xdf)
		n = 2, cp = s[0] & 0x1f;
	else if (s[0] >= 0xe0 && s[0] <= 0xef)
		n = 3, cp = s[0] & 0x0f;
	else if (s[0] >= 0xf0 && s[0] <= 0xf4)
		n = 4, cp = s[0] & 0x07;
	else
		return 0;	/* a continuation byte, an overlong lead, or past U+10FFFF */
	for (size_t i = 1; i < n; i++) {
		if ((s[i] & 0xc0) != 0x80)
			return 0;
		cp = cp << 6 | (s[i] & 0x3f);
	}
	if ((n == 3 && cp < 0x800) || (n == 4 && (cp < 0x10000 || cp > 0x10ffff)) ||
	    (cp >= 0xd800 && cp <= 0xdfff))
		return 0;	/* overlong, out of range, or a surrogate */
	return n;
}

int text_check(const char *s, size_t max, char *why, size_t len)
{
	const unsigned char *p = (const unsigned char *)s;
	size_t n = strlen(s);

	if (n > max) {
		snprintf(why, len, "longer than %zu bytes", max);
		return -EINVAL;
	}
	for (size_t i = 0; i < n;) {
		size_t k = text_utf8_len(p + i);

		if (text_is_control(p[i])) {
			snprintf(why, len, "holds a control character (byte 0x%02x at %zu)", p[i], i);
			return -EINVAL;
		}
		if (k == 0) {
			snprintf(why, len, "is not valid UTF-8 (at byte %zu)", i);
			return -EINVAL;
		}
		i += k;
	}
	return 0;
}

const char *text_number(char *out, size_t len, double x)
{
	char b[32];
	size_t n;

	if (x == floor(x) && fabs(x) < 1e15)	/* 51200, not 5.12e+04 */
		snprintf(b, sizeof(b), "%.0f", x);
	else
		for (int prec = 1; prec <= 17; prec++) {	/* the digits it has, no more */
			snprintf(b, sizeof(b), "%.*g", prec, x);
			if (strtod(b, NULL) == x)
				break;
		}
	if (len == 0)
		return out;
	n = strlen(b) < len ? strlen(b) : len - 1;
	memcpy(out, b, n);
	out[n] = '\0';
	return out;
}
