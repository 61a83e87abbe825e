/* libFuzzer: arbitrary host-link bytes into the frame decoder. Every accepted
 * frame must re-encode to a frame that decodes to the same thing, and every
 * payload the message decoder accepts must re-encode byte for byte. */
#include <stdint.h>
#include <stdlib.h>
#include <string.h>

#include "frame.h"
#include "hs_proto.h"

static void check(int ok)
{
    if (!ok)
        abort();
}

int LLVMFuzzerTestOneInput(const uint8_t *data, size_t size)
{
    hs_frame_decoder_t d, again;
    hs_frame_decoder_init(&d);
    for (size_t i = 0; i < size; i++) {
        if (!hs_frame_rx(&d, data[i]))
            continue;
        uint8_t n = hs_frame_payload_len(&d);
        check(n <= HS_MAX_PAYLOAD);
        uint8_t wire[HS_MAX_WIRE];
        uint8_t w = hs_frame_encode(hs_frame_seq(&d), hs_frame_msg_id(&d), hs_frame_payload(&d), n, wire, sizeof wire);
        check(w == HS_FRAME_WIRE_LEN(n));
        hs_frame_decoder_init(&again);
        int got = 0;
        for (uint8_t k = 0; k < w; k++)
            got += hs_frame_rx(&again, wire[k]);
        check(got == 1 && again.frame_len == d.frame_len && !memcmp(again.raw, d.raw, d.frame_len));

        hs_msg_t m;
        uint8_t detail, p[HS_MAX_PAYLOAD];
        if (hs_msg_decode(hs_frame_msg_id(&d), hs_frame_payload(&d), n, &m, &detail) == 0) {
            int len = hs_msg_encode(hs_frame_msg_id(&d), &m, p);
            check(len == n && !memcmp(p, hs_frame_payload(&d), n));
        }
    }
    return 0;
}
