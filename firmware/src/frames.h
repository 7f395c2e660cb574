/* The serial protocol of fjedr_ros/rig/protocol.py (docs/hardware.md), the board's side.
 *
 *   0xA5 0x5A | type u8 | seq u16 | length u8 | payload | crc u16     (little-endian)
 *
 * crc: CRC-16/CCITT-FALSE over type..payload (avr-libc's _crc_xmodem_update from 0xFFFF).
 * The reader is pure (bytes in, frames out, no registers), so its rules are those of the host's
 * FrameReader: a header of an unknown type or length, or a bad checksum, skips the sync pair only
 * and the search goes on inside the bytes it had taken, where a real frame may start. */
#ifndef FJEDR_FRAMES_H
#define FJEDR_FRAMES_H

#include <stdint.h>

#define FJEDR_CHANNELS 1
#define FJEDR_PROTOCOL_VERSION 1

#define SYNC0 0xA5
#define SYNC1 0x5A

/* host -> board */
#define HELLO 0x01          /* watchdog_ms u16 */
#define SAMPLE_REQUEST 0x02 /* - */
#define DUTY 0x03           /* duty i16 per channel; seq = the sample it answers */
#define STOP 0x04           /* - */
/* board -> host */
#define HELLO_REPLY 0x81    /* version u8, channels u8, adc_bits u8, duty_full_scale u16, watchdog_ms u16 */
#define SAMPLE 0x82         /* per channel: motor u16, joint u16, duty i16; flags u8, time_us u32 */

#define FLAG_WATCHDOG 0x01
#define FLAG_BAD_FRAME 0x02
#define FLAG_BAD_SEQUENCE 0x04
#define FLAG_DUTY_RANGE 0x08
#define FLAG_AMPLIFIER 0x10

#define FRAME_HEADER 6      /* sync pair, type, seq, length */
#define FRAME_OVERHEAD 8    /* header and crc */
#define HOST_PAYLOAD_MAX (2 * FJEDR_CHANNELS)
#define HOST_FRAME_MAX (FRAME_OVERHEAD + HOST_PAYLOAD_MAX)
#define SAMPLE_PAYLOAD (6 * FJEDR_CHANNELS + 5)
#define BOARD_FRAME_MAX (FRAME_OVERHEAD + SAMPLE_PAYLOAD)

typedef struct {
    uint8_t kind;
    uint16_t seq;
    uint8_t length;
    uint8_t payload[HOST_PAYLOAD_MAX];
} frame_t;

typedef struct {
    uint8_t buf[HOST_FRAME_MAX];
    uint8_t n;
    uint16_t skipped;       /* bytes that were no part of a valid frame, since the last take */
} reader_t;

/* Take one byte (there is always room: the buffer never holds more than one frame's bytes). */
void reader_push(reader_t *r, uint8_t byte);

/* The next valid frame among the bytes taken, into *out: 1, or 0 when it needs more bytes. Call it
 * until 0 after each push: a rescan after a bad header can find a whole frame in what was taken. */
uint8_t reader_take(reader_t *r, frame_t *out);

/* A frame with its crc into out (at least FRAME_OVERHEAD + length bytes); its size. */
uint8_t frame_encode(uint8_t *out, uint8_t kind, uint16_t seq, const uint8_t *payload, uint8_t length);

/* a is later than b in 16-bit sequence arithmetic (RFC 1982), as protocol.seq_newer */
static inline uint8_t seq_newer(uint16_t a, uint16_t b)
{
    uint16_t d = (uint16_t)(a - b);
    return d != 0 && d < 0x8000u;
}

#endif
