/*
 * plot_int.h - what plot.c and plot_model.c share, and nothing else
 * includes: starting PLplot on a file written whole or not at all, and
 * ending it.
 */
#ifndef IMPACTD_PLOT_INT_H
#define IMPACTD_PLOT_INT_H

#include "outfile.h"

/*
 * Check that path can be written (PLplot ends the process on a file it
 * cannot open) and start PLplot on a temporary file beside it (outfile.h),
 * the device by the extension: .png, .svg or .pdf. Returns 0, -EINVAL
 * (another extension; logged) or a negative errno.
 */
int plot_int_begin(const char *path, struct outfile *o);
/* End PLplot and move the image into place. 0 or a negative errno (logged). */
int plot_int_finish(struct outfile *o);

#endif
