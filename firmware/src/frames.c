/* The board's frame reader and writer: see frames.h. */
#include "frames.h"

#include <string.h>
#include <util/crc16.h>

static uint16_t crc_over(uint16_t crc, const uint8_t *data, uint8_t n)
{
    while (n--)
        crc = _crc_xmodem_update(crc, *data++);
    return crc;
}

/* The payload length a host frame of this type has (the board knows them all), or -1. */
static int16_t host_payload(uint8_t kind)
{
    switch (kind) {
    case HELLO: return 2;
    case SAMPLE_REQUEST: return 0;
    case DUTY: return 2 * FJEDR_CHANNELS;
    case STOP: return 0;
    default: return -1;
    }
}

static void drop(reader_t *r, uint8_t count)
{
    r->n -= count;
    memmove(r->buf, r->buf + count, r->n);
    r->skipped += count;
}

void reader_push(reader_t *r, uint8_t byte)
{
    r->buf[r->n++] = byte;
}

uint8_t reader_take(reader_t *r, frame_t *out)
{
    for (;;) {
        if (r->n >= 1 && r->buf[0] != SYNC0) {
            drop(r, 1);
            continue;
        }
        if (r->n >= 2 && r->buf[1] != SYNC1) {
            drop(r, 1);
            continue;
        }
        if (r->n < FRAME_HEADER)
            return 0;
        uint8_t kind = r->buf[2], length = r->buf[5];
        if (host_payload(kind) != length) {
            drop(r, 2);              /* no frame: a false sync pair */
            continue;
        }
        uint8_t total = FRAME_OVERHEAD + length;
        if (r->n < total)
            return 0;
        uint16_t crc = crc_over(0xFFFF, r->buf + 2, 4 + length);
        uint16_t sent = (uint16_t)r->buf[total - 2] | ((uint16_t)r->buf[total - 1] << 8);
        if (crc != sent) {
            drop(r, 2);              /* a real frame may start inside this one */
            continue;
        }
        out->kind = kind;
        out->seq = (uint16_t)r->buf[3] | ((uint16_t)r->buf[4] << 8);
        out->length = length;
        memcpy(out->payload, r->buf + FRAME_HEADER, length);
        r->n -= total;
        memmove(r->buf, r->buf + total, r->n);
        return 1;
    }
}

uint8_t frame_encode(uint8_t *out, uint8_t kind, uint16_t seq, const uint8_t *payload, uint8_t length)
{
    out[0] = SYNC0;
    out[1] = SYNC1;
    out[2] = kind;
    out[3] = (uint8_t)seq;
    out[4] = (uint8_t)(seq >> 8);
    out[5] = length;
    memcpy(out + FRAME_HEADER, payload, length);
    uint16_t crc = crc_over(0xFFFF, out + 2, 4 + length);
    out[FRAME_HEADER + length] = (uint8_t)crc;
    out[FRAME_HEADER + length + 1] = (uint8_t)(crc >> 8);
    return FRAME_OVERHEAD + length;
}
