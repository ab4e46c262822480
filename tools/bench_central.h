/*
 * bench_central.h - make bench's central store figures: a stand's 1000
 * runs pushed into PostgreSQL by impactctl sync, and impactctl trend over
 * the 1000 runs read back from it (target: a median under 200 ms).
 */
#ifndef IMPACTD_BENCH_CENTRAL_H
#define IMPACTD_BENCH_CENTRAL_H

/* 1 when the figures were measured and the trend's target met, 0 otherwise (said why). */
int bench_central(const char *b, const char *dir);

#endif
