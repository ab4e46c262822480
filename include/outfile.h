/*
 * outfile.h - a file people name with -o, written whole or not at all.
 *
 * The output goes to a temporary file made with mkstemp in the target's
 * own directory (an unpredictable name, created exclusively: no link
 * planted beforehand can be followed), and is renamed over the target only
 * when it is complete. A target that exists must be a regular file: a
 * symlink, a device, a FIFO or a directory is refused, never replaced (as
 * root, exporting to /dev/null used to turn it into a regular file). It
 * does not write the content (export.h, plot.h). One thread.
 */
#ifndef IMPACTD_OUTFILE_H
#define IMPACTD_OUTFILE_H

#include <stdbool.h>
#include <stdio.h>

struct outfile {
	char path[1024];		/* the target */
	char tmp[1100];			/* the temporary beside it */
	FILE *f;			/* open on tmp, or NULL once released */
	bool made;			/* tmp exists */
};

/*
 * Check path and create its temporary (ending in suffix, ".png" say, for
 * writers that go by the name). Returns 0, or a negative errno (logged,
 * naming path).
 */
int outfile_open(struct outfile *o, const char *path, const char *suffix);
/* Close the stream, keeping the temporary, for a writer that opens it by name (PLplot). */
void outfile_release(struct outfile *o);
/*
 * Finish: with keep, flush and rename the temporary over the target; else
 * (or when that fails) remove it. Returns 0 or a negative errno (logged).
 */
int outfile_close(struct outfile *o, bool keep);

#endif
