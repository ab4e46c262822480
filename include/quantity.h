/*
 * quantity.h - the physical quantities a run stores, described once.
 *
 * Each stored spectrum is one of these: its name (the spectra.quantity
 * column), its unit, whether it is complex (stored with a phase, and with
 * the coherence for an FRF), its UFF 58 function type and ordinate, and
 * the label and dB reference a plot gives it. Every module that names a
 * quantity or a unit reads this table; none spells them again. Constant
 * data: any thread may call it.
 */
#ifndef IMPACTD_QUANTITY_H
#define IMPACTD_QUANTITY_H

#include <stdbool.h>
#include <stddef.h>

enum quantity_id {
	QUANTITY_ACCELERATION,		/* acceleration_spectrum: a response's amplitude */
	QUANTITY_FORCE,			/* force_spectrum: the hammer's amplitude */
	QUANTITY_ACCELERANCE_H1,	/* accelerance_h1: S_fx / S_ff */
	QUANTITY_ACCELERANCE_H2,	/* accelerance_h2: S_xx / S_xf */
	QUANTITY_RECEPTANCE_H1,		/* receptance_h1: H1 / (-w^2) */
	QUANTITY_COUNT
};

struct quantity {
	enum quantity_id id;
	const char *name;		/* as stored: "accelerance_h1" */
	const char *unit;		/* "(m/s^2)/N" */
	bool is_complex;		/* magnitude and phase (an FRF: and coherence) */
	int uff_function;		/* UFF 58 function type: 4 FRF, 12 spectrum */
	int uff_ordinate;		/* UFF 58 ordinate data type: 8 disp., 12 accel., 13 force */
	const char *uff_label;		/* ordinate label: "Acceleration", "Displacement", "Force" */
	const char *uff_units;		/* ordinate numerator units: "m/s^2", "m", "N" */
	const char *label;		/* for an axis: "accelerance H1" */
};

/* The description of id (< QUANTITY_COUNT). */
const struct quantity *quantity_get(enum quantity_id id);
/* The quantity named name, or NULL. */
const struct quantity *quantity_find(const char *name);

#endif
