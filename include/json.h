/*
 * json.h - writing JSON values to a stdio stream.
 *
 * Just the leaves: strings with escaping, numbers with null for NaN and
 * infinity. Callers write the braces and commas. It never parses.
 * Invariant: every string written is valid JSON, and valid UTF-8, whatever
 * bytes it is given (control characters are escaped, a byte that is not
 * UTF-8 becomes U+FFFD).
 */
#ifndef IMPACTD_JSON_H
#define IMPACTD_JSON_H

#include <stdio.h>

/* A JSON string, quoted and escaped. */
void json_str(FILE *out, const char *s);
/* s as a JSON string, or null when s is NULL. */
void json_str_or_null(FILE *out, const char *s);
/* A number with 10 significant digits, or null when v is not finite. */
void json_num(FILE *out, double v);

#endif
