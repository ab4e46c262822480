/*
 * fuzz_ctl.c - libFuzzer harness of the control protocol's parser
 * (`make fuzz`). Every input must give a request that keeps the protocol's
 * promises, or an error with a message; ASan/UBSan catch any read past the
 * input, which libFuzzer hands over in a buffer of exactly its length.
 */
#include "ctlproto.h"

#include <errno.h>
#include <stdint.h>
#include <stdlib.h>
#include <string.h>

int LLVMFuzzerTestOneInput(const uint8_t *data, size_t size);

#define CHECK(x) do { if (!(x)) abort(); } while (0)

int LLVMFuzzerTestOneInput(const uint8_t *data, size_t size)
{
	struct ctl_request req;
	char err[128];
	int rc;

	memset(err, 'X', sizeof(err));
	rc = ctl_parse((const char *)data, size, &req, err, sizeof(err));
	CHECK(memchr(err, '\0', sizeof(err)) != NULL);
	if (rc == 0) {
		CHECK((unsigned)req.cmd <= CTL_REJECT_LAST);
		CHECK(req.version == CTL_VERSION);
		CHECK(memchr(req.wheel, '\0', sizeof(req.wheel)) != NULL);
		CHECK(memchr(req.operator_, '\0', sizeof(req.operator_)) != NULL);
		CHECK(memchr(req.notes, '\0', sizeof(req.notes)) != NULL);
		CHECK(req.cmd != CTL_START || req.wheel[0] != '\0');
		CHECK(req.averages >= 0 && req.averages <= 100000);
		CHECK(size <= CTL_MAX_LINE);
	} else {
		CHECK(rc == -EINVAL || rc == -E2BIG);
		CHECK(err[0] != '\0');
		CHECK(rc != -E2BIG || size > CTL_MAX_LINE);
	}
	return 0;
}
