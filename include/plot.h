/*
 * plot.h - a stored spectrum drawn with PLplot (cairo): PNG or SVG.
 *
 * Magnitude in dB against frequency (log or linear axis), the peaks and
 * antiresonances marked, the wheel model's predicted frequencies of the
 * channel's direction as vertical lines, and the coherence underneath when
 * the run has a hammer. It reads the store and writes one image file.
 *
 * Invariant: the output path is checked for writing before PLplot starts
 * (PLplot ends the process on a file it cannot open), and the image is
 * written to a temporary name and renamed only when complete.
 */
#ifndef IMPACTD_PLOT_H
#define IMPACTD_PLOT_H

#include <stdint.h>

struct store;

/*
 * Plot run's spectrum quantity (NULL: accelerance_h1 when there is one,
 * else acceleration_spectrum) of channel (NULL: radial, else the first
 * response). path ends in .png or .svg. logx: logarithmic frequency axis.
 * Returns 0, -ENOENT (no such run, channel or quantity), -EINVAL (another
 * extension) or a negative errno for a path that cannot be written; all
 * logged.
 */
int plot_run(struct store *st, int64_t run, const char *channel, const char *quantity, int logx,
	     const char *path);

#endif
