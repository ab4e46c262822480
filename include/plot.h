/*
 * plot.h - a stored spectrum drawn with PLplot (cairo): PNG or SVG.
 *
 * A run: magnitude in dB against frequency (log or linear axis), the peaks and
 * antiresonances marked, the wheel model's predicted frequencies of the
 * channel's direction as vertical lines, and the coherence underneath when
 * the run has a hammer, or the modal fit's stabilisation chart. The wheel model: its receptance curves and its
 * frequencies against a parameter. It reads the store (or the model) and
 * writes one image file.
 *
 * Invariant: the output path is checked for writing before PLplot starts
 * (PLplot ends the process on a file it cannot open), and the image is
 * written to a temporary name and renamed only when complete.
 */
#ifndef IMPACTD_PLOT_H
#define IMPACTD_PLOT_H

#include <stddef.h>
#include <stdint.h>

struct store;

#define PLOT_LOGX 1u		/* a logarithmic frequency axis */
#define PLOT_STABILITY 2u	/* the stabilisation chart over the spectrum, in the coherence's place */
#define PLOT_LABELS 4u		/* each peak, and each model frequency, labelled with its frequency */
#define PLOT_PHASE 8u		/* an FRF's phase in a panel of its own (-EINVAL for a real spectrum) */

/*
 * Plot run's spectrum quantity (NULL: accelerance_h1 when there is one,
 * else acceleration_spectrum) of channel (NULL: radial, else the first
 * response). path ends in .png, .svg or .pdf. flags: PLOT_LOGX, PLOT_STABILITY, PLOT_LABELS, PLOT_PHASE
 * (every model order's poles, by their status, on a model-order axis, and
 * the fitted modes as lines). Returns 0, -ENOENT (no such run, channel,
 * quantity or chart), -EINVAL (another extension) or a negative errno for
 * a path that cannot be written; all logged.
 */
int plot_run(struct store *st, int64_t run, const char *channel, const char *quantity,
	     unsigned flags, const char *path);

#define PLOT_MAX_RUNS 8	/* on one figure */
/*
 * runs [n, 1..PLOT_MAX_RUNS] on one figure, one channel and quantity (as
 * plot_run picks them for the first), each curve in a colour of Okabe and
 * Ito's palette (told apart with every common colour-vision deficiency),
 * a key above the frame naming each run, its wheel and start. One run is
 * plot_run; several take PLOT_LOGX only (-EINVAL for the others). Returns
 * as plot_run.
 */
int plot_runs(struct store *st, const int64_t *runs, size_t n, const char *channel,
	      const char *quantity, unsigned flags, const char *path);

struct wheel_params;

/*
 * The model's receptance over [flo, fhi] Hz on a log axis at angle theta
 * [rad]: radial with the hub and the tread alone (paper Fig. 8), or axial
 * (Fig. 11). Returns 0 or a negative errno (logged).
 */
int plot_model_receptance(const struct wheel_params *p, int axial, double theta, double flo,
			  double fhi, const char *path);
/*
 * The radial natural frequencies n = 1..4 while [wheel] key goes from lo
 * to hi (radius: Fig. 5, tread_thickness: Fig. 6). Returns 0 or <0 (logged).
 */
int plot_model_sweep(const struct wheel_params *p, const char *key, double lo, double hi,
		     double step, const char *path);

#endif
