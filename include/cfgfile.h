/*
 * cfgfile.h - a configuration file read as text, checked line by line,
 * and handed to libinih.
 *
 * cfgfile reads a configuration file only when it is a regular file of at
 * most CFGFILE_MAX bytes of text (a FIFO, a device or a directory is
 * refused, never read or waited on), and checks what libinih would
 * otherwise take silently: a line longer than CFGFILE_LINE_MAX, an
 * indented line (libinih's multi-line values, which cannot be switched
 * off), a section or a key given twice. Then its reader feeds libinih line
 * by line, counting lines; a key's value too long for the line buffer
 * libinih was built with is set aside and handed back whole
 * (cfgfile_value), so long paths work and no line is ever split. It does
 * not know what a key means (cfg.h does).
 *
 * Errors name the file and the line: "FILE:LINE: what is wrong".
 * One thread; no state outside a struct cfgfile_reader.
 */
#ifndef IMPACTD_CFGFILE_H
#define IMPACTD_CFGFILE_H

#include <stdbool.h>
#include <stddef.h>

#define CFGFILE_MAX (1 << 20)		/* bytes of a configuration file at most */
#define CFGFILE_LINE_MAX 4096		/* bytes of one line at most, its newline excluded */

/*
 * Read the file at path into *text (malloc'ed, NUL-terminated; the
 * caller frees it). Returns 0, or -ENOENT/-EACCES (cannot read), -EISDIR,
 * -EINVAL (not a regular file, too large, or not text), each logged with
 * the path.
 */
int cfgfile_read(const char *path, char **text);

/*
 * Check text line by line (origin names it in messages): line lengths,
 * indented lines, sections and keys given twice. 0, or -EINVAL (logged).
 */
int cfgfile_check(const char *text, const char *origin);

/* A line reader over checked text, for ini_parse_stream. */
struct cfgfile_reader {
	const char *pos;		/* the next line */
	int line;			/* the line returned last, 1-based */
	bool held;			/* the last line's value was set aside */
	char value[CFGFILE_LINE_MAX + 1];	/* that value, trimmed */
};

/* Start reading text (borrowed: must outlive r). */
void cfgfile_reader_init(struct cfgfile_reader *r, const char *text);
/* ini_reader: the next line into str [size: num]; NULL at the end. stream: the reader. */
char *cfgfile_reader_next(char *str, int num, void *stream);
/* The value libinih passed for the last line, or the whole one set aside for it. */
const char *cfgfile_value(const struct cfgfile_reader *r, const char *value);

#endif
