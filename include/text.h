/*
 * text.h - the text people type: wheel ids, operators, notes.
 *
 * One limit per kind of text, checked where the text comes in (a command
 * line, a request), never a silent cut later; and text that would break a
 * line, a terminal, a log or a JSON reply is refused there too: control
 * characters and invalid UTF-8. It also says where a valid UTF-8 sequence
 * ends, for the writers that escape what they cannot pass (json.h).
 * Pure: any thread.
 */
#ifndef IMPACTD_TEXT_H
#define IMPACTD_TEXT_H

#include <stddef.h>

#define TEXT_WHEEL_MAX 127	/* bytes of a wheel id */
#define TEXT_NOTE_MAX 255	/* bytes of an operator's name or of notes */

/*
 * Is s fit to store: at most max bytes, valid UTF-8, no control character?
 * Returns 0, or -EINVAL with why [size: len] ("longer than 127 bytes",
 * "holds a control character (byte 0x0a at 5)", "is not valid UTF-8 (at
 * byte 3)").
 */
int text_check(const char *s, size_t max, char *why, size_t len);

/* Is byte c a control character (C0 or DEL), which no line of output may carry? */
int text_is_control(unsigned char c);

/* Write every control character of s [size: n bytes] as '?', in place. */
void text_scrub(char *s, size_t n);

/* The length of the valid UTF-8 sequence that starts at s (1 to 4), or 0 if none does. */
size_t text_utf8_len(const unsigned char *s);
/*
 * x as the fewest significant digits that read back as x exactly, into
 * out [len]: 0.004, not 0.0040000000000000001 (%.17g). Returns out.
 */
const char *text_number(char *out, size_t len, double x);

#endif
