/*
 * bench_fit.h - make bench's modal fit figure: the time a run's fit takes.
 */
#ifndef IMPACTD_BENCH_FIT_H
#define IMPACTD_BENCH_FIT_H

/* Print the fit's time per run at 2 and 4 channels, block 16384; 1 when the 2-channel target is met. */
int bench_fit(void);

#endif
