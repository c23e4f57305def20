"""Latency of `uio-fdi detect --follow`: rows of a simulated paper run fed at
1 kHz on a pipe; for each alarm episode, the time from writing the row that
raises it to reading the row `detect` writes for it.

    uio-fdi simulate designs/scenarios/paper.yaml --csv /tmp/run.csv
    python3 scripts/follow_latency.py          # from the repository's root
"""
import subprocess, time, threading
B="target/release/uio-fdi"; D="designs/detectors/paper.detector.yaml"
lines=open("/tmp/run.csv").read().splitlines(keepends=True)
p=subprocess.Popen([B,"detect",D,"--follow"],stdin=subprocess.PIPE,stdout=subprocess.PIPE,bufsize=0)
wrote={}
def writer():
    p.stdin.write(lines[0].encode())
    nxt=time.perf_counter()
    for i,l in enumerate(lines[1:]):
        nxt+=0.001
        while time.perf_counter()<nxt: pass
        wrote[i]=time.perf_counter(); p.stdin.write(l.encode())
    p.stdin.close()
th=threading.Thread(target=writer); th.start()
arr=[]
for out in iter(p.stdout.readline,b""):
    arr.append((time.perf_counter(),out))
th.join(); p.wait()
lat=[]; seen=set()
for t,out in arr[1:]:
    f=out.decode().split(",")
    if f[1]=="" and f[4]=="" and f[0] not in seen:
        seen.add(f[0])
        k=int(round(float(f[0])/0.01))
        lat.append((t-wrote[k])*1e6)
print("rows at 1 kHz; latency (us) from writing the raising row to reading its row:", [round(x) for x in lat])
