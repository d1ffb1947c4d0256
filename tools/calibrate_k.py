"""Measures seed 000's ripeness index k = (R + a*) / G on simulated fruit, to set truss-count's k_range.

For every fully visible, uncut target-ridge fruit in every 15th frame of the given runs, k of the mean colour
of the central half of its box (as truss_count::k_index computes it), split by ground-truth maturity:

    truss sim --seed 7 --out /tmp/k-noon; truss sim --seed 11 --length-m 1.5 --lighting morning --out /tmp/k-morning
    truss sim --seed 11 --length-m 1.5 --lighting evening --out /tmp/k-evening
    python3 tools/calibrate_k.py /tmp/k-noon /tmp/k-morning /tmp/k-evening     # needs numpy and pillow
"""
import csv, collections, numpy as np
from PIL import Image
def lab_a(rgb):
    c=np.array(rgb)/255.0
    lin=np.where(c<=0.04045,c/12.92,((c+0.055)/1.055)**2.4)
    M=np.array([[0.4124564,0.3575761,0.1804375],[0.2126729,0.7151522,0.0721750],[0.0193339,0.1191920,0.9503041]])
    xyz=M@lin; w=np.array([0.95047,1.0,1.08883]); t=xyz/w
    f=np.where(t>216/24389,np.cbrt(t),(24389/27*t+16)/116)
    return 500*(f[0]-f[1])
res={'0':[],'1':[]}
import sys
for run in sys.argv[1:]:
    rows=collections.defaultdict(list)
    for r in csv.DictReader(open(run+'/gt/boxes.csv')):
        if r['class']!='truss' and r['ridge']=='0' and float(r['visibility'])>0.9 and r['cut']=='0': rows[int(r['frame'])].append(r)
    for f in list(rows)[::15]:
        img=np.array(Image.open(f'{run}/rgb/{f:06d}.png')).astype(float)
        for r in rows[f]:
            x1,y1,x2,y2=map(float,(r['x1'],r['y1'],r['x2'],r['y2'])); cx,cy=(x1+x2)/2,(y1+y2)/2; w,h=(x2-x1)/2,(y2-y1)/2
            patch=img[int(cy-h/2):int(cy+h/2):2, int(cx-w/2):int(cx+w/2):2].reshape(-1,3)
            m=np.floor(patch.mean(0))
            k=(m[0]+lab_a(m))/max(m[1],1)
            res['1' if r['class']=='fruit_mature' else '0'].append(k)
for c in res: a=np.array(res[c]); print(c, len(a), np.percentile(a,[1,5,50,95,99]).round(3))
im=np.array(res['0']); ma=np.array(res['1'])
best=max(np.linspace(0,6,601), key=lambda t: (im<t).sum()+(ma>=t).sum())
print('best threshold', best, 'acc', ((im<best).sum()+(ma>=best).sum())/(len(im)+len(ma)))
