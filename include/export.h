/*
 * export.h - a stored run's spectra in the formats analysts' tools read.
 *
 * UFF 58 (ASCII "function at nodal DOF", the exchange format of modal
 * software: ME'scope, Simcenter Testlab, pyuff), CSV and JSON. One UFF
 * dataset per channel and quantity: FRFs (accelerance H1, H2, receptance)
 * as function type 4, complex; spectra (acceleration, force) as type 12,
 * real; the coherence of each response as type 6. UFF 55 ("data at
 * nodes"): the run's fitted modes, one dataset per mode, complex eigenvalue
 * and complex shape. It reads the store and writes one file; it computes
 * nothing.
 *
 * Invariant: the file is written to a temporary name beside the target and
 * renamed into place only when complete, so a failed export never leaves a
 * half-written file under the name asked for.
 */
#ifndef IMPACTD_EXPORT_H
#define IMPACTD_EXPORT_H

#include <stdint.h>

struct store;

enum export_fmt { EXPORT_UFF58, EXPORT_UFF55, EXPORT_CSV, EXPORT_JSON };

/*
 * Export every spectrum of run (UFF 55: every fitted mode) to path.
 * Returns 0, -ENOENT (no such run, or a run without spectra or modes;
 * logged), or a negative errno when path cannot be written (logged with
 * the path).
 */
int export_run(struct store *st, int64_t run, enum export_fmt fmt, const char *path);

/* "uff58", "uff55", "csv" or "json" to a format; -EINVAL for another name. */
int export_parse_format(const char *name, enum export_fmt *fmt);

#endif
