"""``snake_bag``: review a recorded bag: info, export (CSV), plot (PNG), report (one page),
compare (two runs side by side), recover (finish a killed recorder's bag).

Any problem with the bag itself (missing, not MCAP, corrupt) is reported as one line
naming the file and the problem, with exit code 2; so is anything unforeseen (one line, no
traceback). Where rclpy cannot load a type's C support, messages are decoded from the bag's
embedded schemas, with one line on stderr saying so. An unfinished bag (the recorder was
killed: no summary) is read up to its last complete chunk by every verb, which says so on
stderr with the exact ``snake_bag recover`` command that makes a finished copy.
"""

from __future__ import annotations

import argparse
import json
import sys
from pathlib import Path
from typing import Sequence, TextIO

from snake_msgs_py.bag.reader import BagReader, recovered_path
from snake_msgs_py.errors import BagError, SnakeMsgsError

EXIT_BAG_ERROR = 2
EXIT_NOTHING_WRITTEN = 1
NS_PER_S = 1e9
ALLOW_TRUNCATED_HELP = ('accepted for old scripts: an unfinished bag is always read up to its'
                        ' last chunk, with a warning')


def open_bag(path: str, err: TextIO | None = None) -> BagReader:
    """Open a bag for review; an unfinished one is read as far as it goes, with a warning."""
    reader = BagReader(path, allow_truncated=True)
    if reader.truncated:
        print(f'snake_bag: warning: {reader.file_path} is unfinished (no summary: the recorder'
              f' was killed?); read {reader.message_count} messages in {reader.chunk_count}'
              f' complete chunks, the rest is lost. Make a finished copy with:'
              f' {reader.recover_command}', file=err or sys.stderr)
    return reader


def note_fallbacks(reader: BagReader, err: TextIO | None = None) -> None:
    """One line on stderr if some topics were decoded from their schema for want of rclpy."""
    notes = reader.decoder_notes
    if notes:
        first = next(iter(notes.values()))
        print(f'snake_bag: note: {len(notes)} topic(s) decoded from the bag\'s embedded'
              f' schemas, not rclpy ({first}{"; ..." if len(notes) > 1 else ""})',
              file=err or sys.stderr)


def format_info(reader: BagReader) -> str:
    """Human-readable summary: file, duration, and per topic its type, count and rate (Hz)."""
    duration_s = reader.duration_ns / NS_PER_S
    lines = [
        f'bag:       {reader.bag_dir}',
        f'file:      {reader.file_path.name} ({reader.file_path.stat().st_size} bytes,'
        f' {reader.chunk_count} chunks{", TRUNCATED" if reader.truncated else ""})',
        *([f'recover:   {reader.recover_command}'] if reader.truncated else []),
        f'metadata:  version {reader.info.version}' if reader.info else 'metadata:  none',
        f'duration:  {duration_s:.3f} s',
        f'messages:  {reader.message_count}',
        'topics:',
    ]
    width = max((len(t.name) for t in reader.topics.values()), default=0)
    type_width = max((len(t.type) for t in reader.topics.values()), default=0)
    for topic in sorted(reader.topics.values(), key=lambda t: t.name):
        rate = topic.message_count / duration_s if duration_s > 0 else 0.0
        lines.append(f'  {topic.name:<{width}}  {topic.type:<{type_width}}'
                     f'  {topic.message_count:>8} msgs  {rate:9.2f} Hz')
    return '\n'.join(lines)


def cmd_info(args: argparse.Namespace, out: TextIO) -> int:
    """Print the summary of a bag."""
    reader = open_bag(args.bag)
    if args.json:
        duration_s = reader.duration_ns / NS_PER_S
        print(json.dumps({
            'bag': str(reader.bag_dir), 'file': str(reader.file_path),
            'truncated': reader.truncated, 'duration_s': duration_s,
            'recover_command': reader.recover_command if reader.truncated else None,
            'messages': reader.message_count,
            'topics': {t.name: {'type': t.type, 'messages': t.message_count,
                                'rate_hz': t.message_count / duration_s if duration_s else 0.0}
                       for t in sorted(reader.topics.values(), key=lambda t: t.name)},
        }, indent=2), file=out)
    else:
        print(format_info(reader), file=out)
    return 0


def _out_dir(args: argparse.Namespace, reader: BagReader, suffix: str) -> Path:
    if args.out:
        return Path(args.out)
    # Beside the bag, not inside it: the bag directory stays as the recorder left it.
    return reader.bag_dir.parent / f'{reader.bag_dir.name}_{suffix}'


def cmd_export(args: argparse.Namespace, out: TextIO) -> int:
    """One CSV per topic; prints the files written and, on stderr, the topics not exported."""
    from snake_msgs_py.review.export import export_csv
    reader = open_bag(args.bag)
    result = export_csv(reader, _out_dir(args, reader, 'csv'))
    note_fallbacks(reader)
    for topic, path in result.written.items():
        print(f'{topic}: {path} ({result.rows.get(topic, 0)} rows,'
              f' {reader.decoder_names.get(topic, "?")})', file=out)
    for topic, reason in result.skipped.items():
        print(f'snake_bag: not exported: {topic}: {reason}', file=sys.stderr)
    if not result.written:
        print(f'snake_bag: error: nothing exported from {reader.file_path}'
              f' ({len(reader.topics)} topics, none exportable)', file=sys.stderr)
        return EXIT_NOTHING_WRITTEN
    return 0


def cmd_plot(args: argparse.Namespace, out: TextIO) -> int:
    """The PNG figures; prints their paths."""
    from snake_msgs_py.review.analysis import summarise
    from snake_msgs_py.review.plots import plot_all
    reader = open_bag(args.bag)
    figures = plot_all(summarise(reader), _out_dir(args, reader, 'plots'))
    note_fallbacks(reader)
    for path in figures.values():
        print(path, file=out)
    if not figures:
        print('no figures: the bag has no joint_targets, joint_states or body_poses',
              file=sys.stderr)
    return 0


def cmd_report(args: argparse.Namespace, out: TextIO) -> int:
    """Figures, numbers and one page; prints the page's path."""
    from snake_msgs_py.review.analysis import summarise
    from snake_msgs_py.review.report import write_report
    reader = open_bag(args.bag)
    path = write_report(summarise(reader), _out_dir(args, reader, 'report'), args.format)
    note_fallbacks(reader)
    print(path, file=out)
    return 0


def cmd_compare(args: argparse.Namespace, out: TextIO) -> int:
    """Two runs side by side: prints the table; writes compare.md, .json and .png."""
    from snake_msgs_py.review.analysis import summarise
    from snake_msgs_py.review.compare import format_table, write_compare
    first, second = open_bag(args.a), open_bag(args.b)
    a, b = summarise(first), summarise(second)
    target = Path(args.out) if args.out else (
        first.bag_dir.parent / f'{first.bag_dir.name}_vs_{second.bag_dir.name}')
    files = write_compare(a, b, target)
    note_fallbacks(first)
    note_fallbacks(second)
    print(format_table(a, b), file=out)
    print(f'figure: {files["figure"]}', file=out)
    print(f'page:   {files["page"]}', file=out)
    return 0


def recover(source: BagReader, target: Path) -> BagReader:
    """Copy every readable message of a (truncated) bag into a new, finished bag at target."""
    from snake_msgs_py.bag.writer import BagWriter
    with BagWriter(target) as writer:
        channels = {}
        for topic in source.topics.values():
            if topic.schema is None:
                raise BagError(f'{source.file_path}: topic {topic.name} has no schema')
            channels[topic.name] = writer.add_topic(
                topic.name, topic.type, topic.offered_qos_profiles, topic.type_hash,
                topic.schema)
        for message in source.messages():
            writer.write(channels[message.topic], message.data, message.log_time_ns,
                         message.publish_time_ns, message.sequence)
    return BagReader(target)


def cmd_recover(args: argparse.Namespace, out: TextIO) -> int:
    """Rewrite a bag the recorder could not finish (SIGKILL) as a finished copy; prints it."""
    reader = BagReader(args.bag, allow_truncated=True)
    target = Path(args.out) if args.out else recovered_path(reader.bag_dir)
    copy = recover(reader, target)
    print(f'{copy.bag_dir} ({copy.message_count} messages'
          f'{"; the source was truncated" if reader.truncated else ""})', file=out)
    return 0


def build_parser() -> argparse.ArgumentParser:
    """The argument parser of snake_bag."""
    parser = argparse.ArgumentParser(prog='snake_bag', description='Review a recorded bag.')
    commands = parser.add_subparsers(dest='command', required=True)
    info = commands.add_parser('info', help='topics, types, counts, duration, rates')
    info.add_argument('bag', help='bag directory or .mcap file')
    info.add_argument('--allow-truncated', action='store_true', help=ALLOW_TRUNCATED_HELP)
    info.add_argument('--json', action='store_true', help='machine-readable output')
    info.set_defaults(func=cmd_info)
    for name, func, help_text, suffix in (
            ('export', cmd_export, 'one CSV file per topic', 'csv'),
            ('plot', cmd_plot, 'PNG figures: joints, arrival spread, body path', 'plots'),
            ('report', cmd_report, 'one page with the figures and the run\'s numbers',
             'report')):
        sub = commands.add_parser(name, help=help_text)
        sub.add_argument('bag', help='bag directory or .mcap file')
        sub.add_argument('--out', help=f'output directory (default: <bag>_{suffix} beside'
                                       ' the bag)')
        sub.add_argument('--allow-truncated', action='store_true', help=ALLOW_TRUNCATED_HELP)
        if name == 'report':
            sub.add_argument('--format', choices=['md', 'html'], default='md',
                             help='Markdown (default) or HTML')
        sub.set_defaults(func=func)
    cmp = commands.add_parser(
        'compare', help='two runs side by side: numbers, both paths and both joint traces')
    cmp.add_argument('a', help='first bag (A)')
    cmp.add_argument('b', help='second bag (B)')
    cmp.add_argument('--out', help='output directory (default: <A>_vs_<B> beside A)')
    cmp.add_argument('--allow-truncated', action='store_true', help=argparse.SUPPRESS)
    cmp.set_defaults(func=cmd_compare)
    rec = commands.add_parser(
        'recover', help='copy what a killed recorder left (up to its last chunk) into a'
                        ' finished bag that every reader opens')
    rec.add_argument('bag', help='bag directory or .mcap file')
    rec.add_argument('--out', help='new bag directory (default: <bag>_recovered beside it)')
    rec.set_defaults(func=cmd_recover)
    return parser


def main(argv: Sequence[str] | None = None, out: TextIO | None = None) -> int:
    """Entry point; returns (and exits with) 0, or 2 for a bag problem."""
    out = out or sys.stdout
    parser = build_parser()
    args = parser.parse_args(argv)
    try:
        code = int(args.func(args, out))
    except BagError as err:
        print(f'snake_bag: error: {err}', file=sys.stderr)
        code = EXIT_BAG_ERROR
    except SnakeMsgsError as err:
        print(f'snake_bag: error: {err}', file=sys.stderr)
        code = 1
    except Exception as err:  # noqa: BLE001  the command line's last word: one line, no traceback
        print(f'snake_bag: error: {args.command} failed on an unforeseen problem:'
              f' {type(err).__name__}: {str(err)[:200]}', file=sys.stderr)
        code = EXIT_BAG_ERROR
    if argv is None:
        sys.exit(code)
    return code
